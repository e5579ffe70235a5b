"""The reservoir window's 20 neuron steps alone (input currents given), as `lax.scan` (the code's
form) and as a Python loop, 50 windows of 256 lanes x 1020 neurons vmapped; the second argument
turns XLA's CPU fusion emitters on (1) or off (0, the sweep's setting). Prints the fused kernels
of each program, whether both give the same states and counts, and their times.

    python experiments/benchmarks/window_steps.py 256 0
"""
import re
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import ReservoirConfig

L = int(sys.argv[1]); opts = {"xla_cpu_use_fusion_emitters": bool(int(sys.argv[2]))}
cfg = ReservoirConfig()
params = jax.vmap(lambda k: res.init_params(k, cfg, 60))(jax.random.split(jax.random.key(0), L))
state0 = jax.vmap(lambda _: res.init_state(cfg))(jnp.arange(L))
inp = 60.0 * (jax.random.uniform(jax.random.key(1), (50, L, 20, 1020)) < 0.3).astype(jnp.float32)  # input currents given
def scan_window(s, i_in, p):
    f = res.step_factors(p, cfg)
    def body(s, x):
        return res.neuron_step(s, x, p, cfg, 0.0, f)
    s, spk = jax.lax.scan(body, s, i_in, unroll=cfg.scan_unroll)
    return s, spk.sum(0)
def python_window(s, i_in, p):
    f = res.step_factors(p, cfg); n = 0.0
    for t in range(i_in.shape[0]):
        s, spk = res.neuron_step(s, i_in[t], p, cfg, 0.0, f); n = n + spk
    return s, n
def make(win):
    def many(s, inp, p):
        return jax.lax.scan(lambda s, x: jax.vmap(win)(s, x, p), s, inp)
    return jax.jit(many, compiler_options=opts).lower(state0, inp, params).compile()
A, B = make(scan_window), make(python_window)
for n, c in (("scan", A), ("python", B)):
    print(n, "fusions in the loop body:", len(re.findall(r"= \S+ fusion\(", c.as_text())))
ra, rb = A(state0, inp, params), B(state0, inp, params)
print("equal", all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(ra), jax.tree.leaves(rb))))
for n, f in [("scan", A), ("python", B)] * 2:
    t0 = time.perf_counter(); jax.block_until_ready(f(state0, inp, params)); dt = time.perf_counter() - t0
    print(n, f"{dt / (50 * L) * 1e6:.0f} us per lane-window (steps only)")
