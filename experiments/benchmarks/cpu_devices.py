"""The same lanes on one and on two host devices of the CPU, the sweep's own sharded program
(`runner.Runner`), compiled once each and timed interleaved in one process; prints whether the
first chunk's per-episode metrics agree and the lane-steps/s of three further chunks each.

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python experiments/benchmarks/cpu_devices.py 64 1020 1
    (arguments: trial lanes, neurons, updates per chunk)
"""

import sys
import time

import jax
import numpy as np

from airhockey_jax.benchmarks.workload import bench_run
from airhockey_jax.running.runner import Runner

L, N, U = (int(a) for a in sys.argv[1:4])
runs = {}
for d in (1, 2):
    r = Runner(bench_run(L, U, N, n_devices=d))
    s = r.init(r.keys, r.conditions)
    t0 = time.perf_counter()
    s, m = r.run_chunk(s, r.conditions)
    jax.block_until_ready(m)
    runs[d] = [r, s, m, time.perf_counter() - t0]
same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(jax.tree.leaves(runs[1][2]), jax.tree.leaves(runs[2][2])))
print("first chunk's metrics equal:", same)
rates = {1: [], 2: []}
for _ in range(3):
    for d in (1, 2):
        r, s = runs[d][:2]
        t0 = time.perf_counter()
        s, m = r.run_chunk(s, r.conditions)
        jax.block_until_ready(m)
        rates[d].append(int(np.asarray(jax.device_get(m["length"])).sum()) / (time.perf_counter() - t0))
        runs[d][1] = s
for d in (1, 2):
    print(f"{L} lanes x {N} neurons on {d} device(s): first call {runs[d][3]:.1f} s, lane-steps/s",
          [round(x) for x in rates[d]])
