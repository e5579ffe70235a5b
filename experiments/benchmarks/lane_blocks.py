"""Lanes outer: the trainer's chunk over blocks of lanes (`lax.map` over blocks of a vmapped
chunk) against all lanes in one vmap, side by side in one process on the CPU, with the results
compared bit for bit.

    python experiments/benchmarks/lane_blocks.py --lanes 256 --neurons 1020 --updates 2 --blocks 0 8 32

Each lane's computation is the same in both forms; what changes is the loop order: a block's
state, reservoir parameters and physics stay in cache while its whole chunk runs, and a block's
auto-reset loop ends with its own lanes. Prints lane-steps/s per form (timed calls interleaved)
and whether the per-episode metrics and the final weights equal the one-vmap form's.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

from airhockey_jax.benchmarks.workload import bench_run, bench_trainer


def blocked(fn, block: int):
    """fn over lanes (leading axis) as a `lax.map` over blocks of `block` lanes, each vmapped."""
    if block <= 0:
        return jax.vmap(fn)

    def run(state):
        lanes = jax.tree.leaves(state)[0].shape[0]
        split = lambda x: x.reshape((lanes // block, block) + x.shape[1:])
        out = jax.lax.map(jax.vmap(fn), jax.tree.map(split, state))
        return jax.tree.map(lambda x: x.reshape((lanes,) + x.shape[2:]), out)

    return run


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lanes", type=int, default=256)
    ap.add_argument("--neurons", type=int, default=1020)
    ap.add_argument("--updates", type=int, default=2)
    ap.add_argument("--blocks", type=int, nargs="+", default=[0, 8, 32])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    run = bench_run(args.lanes, args.updates, args.neurons)
    fns, cond, state0, options = bench_trainer(run)
    seeds = run.n_seeds
    progs, rows = {}, {}
    for b in args.blocks:
        if b > 0 and seeds % b:
            raise SystemExit(f"--blocks {b} must divide the {seeds} seeds")
        t0 = time.perf_counter()
        progs[b] = jax.jit(blocked(lambda s: fns.run(s, cond, args.updates), b // 1), compiler_options=options)
        progs[b] = progs[b].lower(state0).compile()
        rows[b] = {"block_seeds": b, "compile_s": round(time.perf_counter() - t0, 1), "s": []}
    ref = None
    for _ in range(args.repeats):
        for b in args.blocks:
            t0 = time.perf_counter()
            state, m = progs[b](state0)
            jax.block_until_ready(m)
            rows[b]["s"].append(round(time.perf_counter() - t0, 3))
            got = jax.device_get((state.weights, m))
            if ref is None:
                ref = got
            rows[b]["equal"] = all(np.array_equal(a, c) for a, c in zip(jax.tree.leaves(ref), jax.tree.leaves(got)))
            rows[b]["lane_steps_per_s"] = round(float(np.asarray(m["length"]).sum()) / min(rows[b]["s"]), 1)
    for b in args.blocks:
        print(json.dumps(rows[b]), flush=True)


if __name__ == "__main__":
    main()
