"""How long JAX takes to trace and lower an experiment's training chunk (the sweep's program), and
how many Python calls one trace makes (cProfile): a trace-time lever's figures, with no XLA
compile. Each repeat starts from cleared caches (`jax.clear_caches`).

    python experiments/benchmarks/trace_chunk.py [--experiment smoke] [--repeats 3] [--set KEY=VALUE ...]

Run it from two trees in turn (`cd TREE && PYTHONPATH=$PWD python .../trace_chunk.py`) to compare
a change with the code before it: the call count is deterministic, the seconds swing with the
machine's pace.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import jax

from airhockey_jax.benchmarks.compile import count_eqns, sweep_programs
from airhockey_jax.running.experiment import build_run_config, compose
from airhockey_jax.running.runner import Runner, quiet_libraries, use_partitioner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="smoke")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--set", nargs="*", default=[], help="config overrides, KEY=VALUE")
    args = parser.parse_args()
    quiet_libraries()
    run = build_run_config(compose([f"+experiment={args.experiment}", "compilation_cache_dir=null", *args.set])[0])
    use_partitioner(run)
    chunk, *chunk_args = sweep_programs(Runner(run))["train_chunk"]
    trace = lambda: chunk.trace(*chunk_args)
    traces, lowers = [], []
    for _ in range(args.repeats):
        jax.clear_caches()
        t0 = time.perf_counter()
        traced = trace()
        t1 = time.perf_counter()
        traced.lower()
        traces.append(t1 - t0)
        lowers.append(time.perf_counter() - t1)
    jax.clear_caches()
    profile = cProfile.Profile()
    profile.enable()
    traced = trace()
    profile.disable()
    print(f"+experiment={args.experiment}: trace s {' '.join(f'{t:.2f}' for t in traces)}; "
          f"lower s {' '.join(f'{t:.2f}' for t in lowers)}; one trace {pstats.Stats(profile).total_calls} Python calls, "
          f"{count_eqns(traced.jaxpr)} jaxpr equations")


if __name__ == "__main__":
    main()
