"""The same lanes on one and on two (or the given numbers of) host devices of the CPU, the
sweep's own sharded program (`runner.Runner`), compiled once each and timed interleaved in one
process; prints whether the first chunk's per-episode metrics agree and the lane-steps/s of
three further chunks each.

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python experiments/benchmarks/cpu_devices.py 64 1020 1
    XLA_FLAGS=--xla_force_host_platform_device_count=4 python experiments/benchmarks/cpu_devices.py 256 1020 1 1,2,4
    (arguments: trial lanes, neurons, updates per chunk[, device counts])
"""

import sys
import time

import jax
import numpy as np

from airhockey_jax.benchmarks.workload import bench_run
from airhockey_jax.running.runner import Runner

L, N, U = (int(a) for a in sys.argv[1:4])
COUNTS = [int(d) for d in sys.argv[4].split(",")] if len(sys.argv) > 4 else [1, 2]
runs = {}
for d in COUNTS:
    r = Runner(bench_run(L, U, N, n_devices=d))
    s = r.init(r.keys, r.conditions)
    t0 = time.perf_counter()
    s, m = r.run_chunk(s, r.conditions)
    jax.block_until_ready(m)
    runs[d] = [r, s, m, time.perf_counter() - t0]
same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(jax.tree.leaves(runs[COUNTS[0]][2]), jax.tree.leaves(runs[COUNTS[-1]][2])))
print("first chunk's metrics equal:", same)
rates = {d: [] for d in COUNTS}
for _ in range(3):
    for d in COUNTS:
        r, s = runs[d][:2]
        t0 = time.perf_counter()
        s, m = r.run_chunk(s, r.conditions)
        jax.block_until_ready(m)
        rates[d].append(int(np.asarray(jax.device_get(m["length"])).sum()) / (time.perf_counter() - t0))
        runs[d][1] = s
for d in COUNTS:
    print(f"{L} lanes x {N} neurons on {d} device(s): first call {runs[d][3]:.1f} s, lane-steps/s",
          [round(x) for x in rates[d]])
