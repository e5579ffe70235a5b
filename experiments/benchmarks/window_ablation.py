"""What the reservoir's window costs inside the sweep's program: the benchmarks' workload with
the window as configured, with only its input product (no neuron dynamics: counts from the
summed input currents) and with neither (counts from the input spikes), compiled once each and
timed interleaved in one process, three chunks each (lane-steps/s; the agents then act
differently, so this apportions time, it is no result).

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python experiments/benchmarks/window_ablation.py 256 1020 1 2
    (arguments: trial lanes, neurons, updates per chunk, devices[, --set overrides as KEY=VALUE ...])
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.agent import agent as agent_lib
from airhockey_jax.agent import reservoir as res
from airhockey_jax.benchmarks.workload import bench_run
from airhockey_jax.running import runner

L, N, U, D = (int(a) for a in sys.argv[1:5])
OVERRIDES = sys.argv[5:]


def product_only(state, in_spikes, params, cfg, key=None, max_active=None):
    return state, (in_spikes @ params.w_in_pA.T).sum(0) * 1e-3


def neither(state, in_spikes, params, cfg, key=None, max_active=None):
    return state, jnp.zeros(cfg.n_neurons) + in_spikes.sum() * 1e-3


runs = {}
for name, window in (("window", res.run_window), ("input product only", product_only), ("neither", neither)):
    agent_lib.WINDOWS["adex"] = window
    runner._programs.cache_clear()  # the programs are cached by config, which the patch does not change
    r = runner.Runner(bench_run(L, U, N, overrides=OVERRIDES, n_devices=D))
    s = r.init(r.keys, r.conditions)
    s, m = r.run_chunk(s, r.conditions)
    jax.block_until_ready(m)
    runs[name] = [r, s, []]
agent_lib.WINDOWS["adex"] = res.run_window
for _ in range(3):
    for name, (r, s, rates) in runs.items():
        t0 = time.perf_counter()
        s, m = r.run_chunk(s, r.conditions)
        jax.block_until_ready(m)
        rates.append(int(np.asarray(jax.device_get(m["length"])).sum()) / (time.perf_counter() - t0))
        runs[name][1] = s
for name, (_, _, rates) in runs.items():
    print(f"{name}: lane-steps/s {[round(x) for x in rates]}")
