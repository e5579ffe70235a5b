"""The reservoir window with its spike counts summed in the scan's carry against `run_window`
(the counts stacked over steps, then summed), 50 windows of 256 lanes x 1020 neurons vmapped,
random input spikes at p = 0.1 per ms, the sweep's CPU compile options; prints whether both give
the same states and counts, and each form's time (two interleaved calls each).

    python experiments/benchmarks/window_carry.py 256
"""
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import ReservoirConfig

L = int(sys.argv[1]); opts = {"xla_cpu_use_fusion_emitters": False}
cfg = ReservoirConfig()
params = jax.vmap(lambda k: res.init_params(k, cfg, 60))(jax.random.split(jax.random.key(0), L))
state0 = jax.vmap(lambda _: res.init_state(cfg))(jnp.arange(L))
spk = (jax.random.uniform(jax.random.key(1), (50, L, 20, 60)) < 0.1).astype(jnp.float32)

def window_carry(state, in_spikes, params, cfg):
    input_pA = in_spikes @ params.w_in_pA.T
    factors = res.step_factors(params, cfg)
    def body(c, i_in):
        s, n = c
        s, spk = res.neuron_step(s, i_in, params, cfg, 0.0, factors)
        return (s, n + spk), None
    (state, counts), _ = jax.lax.scan(body, (state, jnp.zeros(cfg.n_neurons)), input_pA, unroll=cfg.scan_unroll)
    return state, counts

def make(win):
    def many(state, spk, params):
        def body(s, x):
            s, c = jax.vmap(lambda s, x, p: win(s, x, p, cfg))(s, x, params)
            return s, c
        return jax.lax.scan(body, state, spk)
    return jax.jit(many, compiler_options=opts).lower(state0, spk, params).compile()
A = make(lambda s, x, p, c: res.run_window(s, x, p, c)); B = make(window_carry)
ra = A(state0, spk, params); rb = B(state0, spk, params)
print("equal", all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(ra), jax.tree.leaves(rb))))
for name, f in [("ys", A), ("carry", B), ("ys", A), ("carry", B)]:
    t0 = time.perf_counter(); jax.block_until_ready(f(state0, spk, params)); dt = time.perf_counter() - t0
    print(name, f"{dt:.2f} s, {dt / (50 * L) * 1e6:.0f} us per lane-window")
