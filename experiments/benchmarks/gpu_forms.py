"""Where a GPU lane-step's time goes, and what each program form costs in compile and run time.

    python experiments/benchmarks/gpu_forms.py physics FORM LANES   # the physics control step alone
    python experiments/benchmarks/gpu_forms.py agent WINDOW_FORM INPUT_PRODUCT LANES   # the decision alone
    python experiments/benchmarks/gpu_forms.py window-check LANES   # scan vs fused window, max |diff|
    python experiments/benchmarks/gpu_forms.py profile LANES OUT_DIR [KEY=VALUE ...]   # one chunk's trace
    python experiments/benchmarks/gpu_forms.py summarise TRACE.json.gz [TOP]   # GPU time by kernel

`physics` and `agent` jit one piece of `+experiment=paper`'s step (`benchmarks.compile.piece_fns`'s
physics or agent decision) over LANES lanes of reset states and print one JSON line: compile
seconds, seconds a call (20 calls), lane-steps/s and a checksum of the outputs (forms that give the
same numbers give the same checksum). `window-check` chains 10 decisions of the agent in both
window forms. `profile` traces one training chunk of `benchmarks agent`'s run (perfetto trace
under OUT_DIR); `summarise` sums a trace's complete events by name for each thread (on a GPU: each
stream's kernels). Run on a GPU by `gpu_forms.sh`.
"""

from __future__ import annotations

import collections
import glob
import gzip
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np


def _paper(*overrides):
    from airhockey_jax.running.experiment import build_run_config, compose
    from airhockey_jax.running.runner import Runner
    from airhockey_jax.task.env import AirHockeyEnv

    run = build_run_config(compose(["+experiment=paper", "compilation_cache_dir=null", *overrides])[0])
    runner = Runner(run)
    return run, runner, AirHockeyEnv(run.env), jax.tree.map(lambda x: x[0], runner.conditions)


def _time(f, *args) -> dict:
    t0 = time.perf_counter()
    c = f.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(c(*args))
    t0 = time.perf_counter()
    for _ in range(20):
        out = c(*args)
    jax.block_until_ready(out)
    per = (time.perf_counter() - t0) / 20
    lanes = jax.tree.leaves(args)[0].shape[0]
    floats = [x for x in jax.tree.leaves(out) if jnp.issubdtype(x.dtype, jnp.floating)]
    return dict(lanes=lanes, compile_s=compile_s, s_per_call=per, lane_steps_per_s=lanes / per,
                checksum=float(sum(jnp.abs(x).sum() for x in floats)))


def _agent_lanes(run, runner, env, cond, lanes):
    from airhockey_jax.agent.agent import Agent

    agent = Agent(run.agent, run.env.control_dt_s)
    keys = jax.random.split(jax.random.key(0), lanes)
    state = jax.jit(jax.vmap(runner.fns.init, in_axes=(0, None)))(keys, cond)
    obs, _ = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, cond.task)
    a = jax.jit(jax.vmap(lambda o, r: agent.reset(o, r, cond.encoder)))(obs, state.reservoir)
    act = jax.jit(jax.vmap(lambda a, o, w, r, k: agent.act(a, o, w, r, cond.encoder, k, False)))
    return act, a, obs, state, keys


def physics(form: str, lanes: int):
    run, runner, env, cond = _paper(f"env.planar_kernel={form}")
    keys = jax.random.split(jax.random.key(0), lanes)
    _, s = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, cond.task)
    f = jax.jit(jax.vmap(lambda s: env.physics.control_step(s.physics, s.qd_filt, env.joint_commands(s.plan)[0])))
    print(json.dumps(dict(piece="physics", form=form, **_time(f, s))), flush=True)


def agent(window_form: str, input_product: str, lanes: int):
    run, runner, env, cond = _paper(f"agent.reservoir.window_form={window_form}",
                                    f"agent.reservoir.input_product={input_product}")
    act, a, obs, state, keys = _agent_lanes(run, runner, env, cond, lanes)
    print(json.dumps(dict(piece="agent_act", window_form=window_form, input_product=input_product,
                          **_time(act, a, obs, state.weights, state.reservoir, keys))), flush=True)


def window_check(lanes: int):
    outs = {}
    for form in ("scan", "fused"):
        run, runner, env, cond = _paper(f"agent.reservoir.window_form={form}")
        act, a, obs, state, _ = _agent_lanes(run, runner, env, cond, lanes)
        outs[form] = []
        for t in range(10):  # the observations scaled step by step, so each window differs
            o = jax.tree.map(lambda x: x * (1.0 + 0.05 * t), obs)
            a, pi, action = act(a, o, state.weights, state.reservoir, jax.random.split(jax.random.key(t + 1), lanes))
            outs[form].append(jax.device_get((a, pi, action)))
    diffs = [max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64))))
                 for x, y in zip(jax.tree.leaves(ra), jax.tree.leaves(rb))) for ra, rb in zip(outs["scan"], outs["fused"])]
    print(json.dumps(dict(check="window scan vs fused", lanes=lanes, max_abs_diff_per_decision=diffs)), flush=True)


def profile(lanes: int, out_dir: str, *overrides):
    from airhockey_jax.benchmarks.workload import bench_run
    from airhockey_jax.running.runner import Runner

    runner = Runner(bench_run(lanes, 2, 1020, tuple(overrides)))
    conds, mode = runner.conditions, (runner.eval_key, runner.training)
    f = runner.chunk.lower(runner.init(runner.keys, conds), conds, *mode).compile()

    def chunk():  # the state is donated: a fresh one each call
        state = jax.block_until_ready(runner.init(runner.keys, conds))
        t0 = time.perf_counter()
        jax.block_until_ready(f(state, conds, *mode)[1])
        return time.perf_counter() - t0

    chunk()
    untraced = chunk()
    with jax.profiler.trace(out_dir, create_perfetto_trace=True):
        traced = chunk()
    print(json.dumps(dict(profile=lanes, untraced_s=untraced, traced_s=traced,
                          trace=glob.glob(f"{out_dir}/**/perfetto_trace.json.gz", recursive=True))), flush=True)


def summarise(path: str, top: int = 40):
    data = json.load(gzip.open(path))
    events = data["traceEvents"] if isinstance(data, dict) else data
    names = {(e["pid"], e.get("tid") if e["name"] == "thread_name" else None): e["args"]["name"]
             for e in events if e.get("ph") == "M" and e.get("name") in ("process_name", "thread_name")}
    total, count = collections.defaultdict(collections.Counter), collections.defaultdict(collections.Counter)
    for e in events:
        if e.get("ph") == "X":
            group = f"{names.get((e['pid'], None), e['pid'])} / {names.get((e['pid'], e.get('tid')), e.get('tid'))}"
            total[group][e["name"]] += e.get("dur", 0)
            count[group][e["name"]] += 1
    for group, c in total.items():
        if sum(c.values()) >= 1000:  # 1 ms
            print(f"## {group}: {sum(c.values()) / 1e3:.1f} ms in {sum(count[group].values())} events")
            for name, us in c.most_common(top):
                print(f"  {us / 1e3:9.2f} ms {count[group][name]:7d}  {name[:150]}")


if __name__ == "__main__":
    mode, *rest = sys.argv[1:]
    ints = lambda xs: [int(x) if x.isdigit() else x for x in xs]
    {"physics": physics, "agent": agent, "window-check": window_check, "profile": profile,
     "summarise": summarise}[mode](*ints(rest))
