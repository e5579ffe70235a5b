"""Where the time of one training chunk goes, by the source function each of XLA's fused
kernels comes from: the benchmarks' workload (`benchmarks.workload.bench_run`), one timed call
traced with `jax.profiler` (Perfetto JSON), each kernel's time attributed to the innermost
source frame XLA's metadata names for it.

    python experiments/benchmarks/profile_chunk.py --lanes 256 --neurons 1020 --top 20

Which events are kernels (`kernel_times`): on a GPU the device's stream lines, where each
kernel runs once and nothing nests (the device's op lines repeat the kernels under their HLO
ops, a `while` spanning its whole body); on the CPU every complete event, by self time (the
host threads nest). Control-flow ops (`while`, `conditional`, `call`) hold no time of their own.
Prints a table: source (file:function), share of the kernels' time, kernels, calls; then the
largest kernels, those XLA's metadata does not name (a Pallas/Triton or cuBLAS kernel on a GPU)
under their own names, and the lines the time was read from. The tracer keeps its first
million events, so a long chunk is profiled over its first control steps; the shares are of
what it kept.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import tempfile
import time

import jax
import jax.numpy as jnp

from airhockey_jax.benchmarks.workload import bench_run, bench_trainer


def frames_of(hlo: str) -> dict:
    """instruction name -> 'file:function' of its innermost source frame (HLO's stack-frame table)."""
    section = lambda name: hlo.split(f"\n{name}\n", 1)[1].split("\n\n", 1)[0] if f"\n{name}\n" in hlo else ""
    files = dict(re.findall(r'^(\d+) "(.*)"$', section("FileNames"), re.M))
    funcs = dict(re.findall(r'^(\d+) "(.*)"$', section("FunctionNames"), re.M))
    locs = {i: (f, fn, ln) for i, f, fn, ln in re.findall(
        r"^(\d+) \{file_name_id=(\d+) function_name_id=(\d+) line=(\d+)", section("FileLocations"), re.M)}
    frames = dict(re.findall(r"^(\d+) \{file_location_id=(\d+)", section("StackFrames"), re.M))
    out = {}
    for name, frame in re.findall(r"^\s*(?:ROOT )?%([\w.\-]+) = .*stack_frame_id=(\d+)", hlo, re.M):
        f, fn, ln = locs.get(frames.get(frame, ""), ("", "", ""))
        path = files.get(f, "?")
        out[name] = f"{path.split('airhockey_jax/')[-1]}:{funcs.get(fn, '?')}:{ln}"
    return out


def self_times(events: list) -> collections.Counter:
    """Self time (us) by event name of the complete events, per thread."""
    by_thread = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X":
            by_thread[(e["pid"], e["tid"])].append(e)
    out = collections.Counter()

    def close(stack):  # the innermost open event ends: its self time, and its time to its parent
        _, name, child, dur = stack.pop()
        out[name] += dur - child
        if stack:
            stack[-1][2] += dur

    for evs in by_thread.values():
        evs.sort(key=lambda e: (e["ts"], -e.get("dur", 0)))
        stack = []  # [end, name, child time, duration]
        for e in evs:
            while stack and stack[-1][0] <= e["ts"]:
                close(stack)
            stack.append([e["ts"] + e.get("dur", 0), e["name"], 0, e.get("dur", 0)])
        while stack:
            close(stack)
    return out


CONTROL_FLOW = re.compile(r"^(while|conditional|call)(\.\d+)?$")


def line_names(events: list) -> dict:
    """(pid, tid) -> 'process / thread' from the trace's metadata events."""
    procs = {e["pid"]: e.get("args", {}).get("name", "") for e in events
             if e.get("ph") == "M" and e.get("name") == "process_name"}
    return {(e["pid"], e.get("tid")): f"{procs.get(e['pid'], '?')} / {e.get('args', {}).get('name', '')}"
            for e in events if e.get("ph") == "M" and e.get("name") == "thread_name"}


def kernel_times(events: list) -> tuple:
    """(kernel name -> us, kernel name -> calls, the GPU stream lines read): a GPU's stream lines,
    each kernel's duration (they do not nest) and launches, where the trace has them; else every
    line's self times (`self_times`) and events, and no stream lines."""
    names = line_names(events)
    streams = {k for k, n in names.items() if "/device:GPU" in n and "Stream" in n.split(" / ")[-1]}
    read = [e for e in events if e.get("ph") == "X" and (not streams or (e["pid"], e["tid"]) in streams)]
    calls = collections.Counter(e["name"] for e in read)
    if not streams:
        return self_times(events), calls, []
    out = collections.Counter()
    for e in read:
        out[e["name"]] += e.get("dur", 0)
    return out, calls, sorted(names[k] for k in streams)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lanes", type=int, default=256)
    ap.add_argument("--neurons", type=int, default=1020)
    ap.add_argument("--top", type=int, default=20)
    args = ap.parse_args()
    run = bench_run(args.lanes, 1, args.neurons)
    fns, cond, state, options = bench_trainer(run)
    conds = jax.tree.map(lambda x: jnp.broadcast_to(x, (run.n_seeds, *x.shape)), cond)  # a seed's lane each
    # the sweep's form: one loop over the lanes (`chunk_lanes`), training
    f = jax.jit(lambda s, c: fns.chunk_lanes(s, c, 1, 0, None, False)[:2], compiler_options=options)
    compiled = f.lower(state, conds).compile()
    jax.block_until_ready(compiled(state, conds))
    where = frames_of(compiled.as_text())
    out_dir = tempfile.mkdtemp()
    with jax.profiler.trace(out_dir, create_perfetto_trace=True):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(state, conds))
        wall = time.perf_counter() - t0
    trace = glob.glob(os.path.join(out_dir, "plugins", "profile", "*", "perfetto_trace.json.gz"))[0]
    events = json.load(gzip.open(trace))
    events = events["traceEvents"] if isinstance(events, dict) else events
    times, calls, streams = kernel_times(events)  # calls from the lines the times come from (a GPU's op
    # lines repeat its kernels' names)
    times = {n: t for n, t in times.items() if not CONTROL_FLOW.match(n)}
    # a GPU kernel is named after its HLO instruction with "." as "_" (loop_add_fusion_1)
    where.update({n.replace(".", "_"): w for n, w in list(where.items()) if n.replace(".", "_") not in where})
    kernels = {n: t for n, t in times.items() if n in where}
    unnamed = {n: t for n, t in times.items() if n not in where and not n.startswith("$")}  # "$...": Python frames
    total = sum(kernels.values()) + (sum(unnamed.values()) if streams else 0)
    by_src, n_k, n_c = collections.Counter(), collections.Counter(), collections.Counter()
    for n, t in kernels.items():
        src = where[n].rsplit(":", 1)[0]
        by_src[src] += t
        n_k[src] += 1
        n_c[src] += calls[n]
    print(f"{args.lanes} lanes, {args.neurons} neurons: one update {wall:.2f} s; traced kernels' time "
          f"{total / 1e6:.2f} s of {len(events)} events ({len(kernels)} kernels named by XLA's metadata)")
    print("| source (file:function) | share of kernel time | kernels | calls |")
    print("|---|---|---|---|")
    for src, t in by_src.most_common(args.top):
        print(f"| {src} | {100 * t / total:.1f} % | {n_k[src]} | {n_c[src]} |")
    print("| (largest kernels) | | | |")
    for n, t in sorted(kernels.items(), key=lambda kv: -kv[1])[:8]:
        print(f"| {n} ({where[n]}) | {100 * t / total:.1f} % | 1 | {calls[n]} |")
    if streams:  # on the CPU the unnamed events are the runtime's own
        print("| (kernels the metadata does not name) | | | |")
        for n, t in sorted(unnamed.items(), key=lambda kv: -kv[1])[:8]:
            print(f"| {n[:90]} | {100 * t / total:.1f} % | 1 | {calls[n]} |")
    print("time read from: " + ("; ".join(streams) if streams else "every line (self times)"))


if __name__ == "__main__":
    main()
