"""The reservoir window's input product alone, four ways, side by side: the window's spikes
(20 x 60, random at p = 0.1 per ms) against each lane's (1020 x 60) input weights, 50 windows of
256 lanes vmapped, the sweep's CPU compile options; prints whether each form equals
`in_spikes @ w_in.T` bit for bit and its time per lane and window.

    python experiments/benchmarks/input_product.py 256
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
spk = (jax.random.uniform(jax.random.key(1), (50, L, 20, 60)) < 0.1).astype(jnp.float32)
forms = {
 "s @ w.T": lambda s, w: s @ w.T,
 "(w @ s.T).T": lambda s, w: (w @ s.T).T,
 "einsum tj,ij": lambda s, w: jnp.einsum("tj,ij->ti", s, w),
 "sum of columns": lambda s, w: (s[:, None, :] * w[None, :, :]).sum(-1),
}
progs = {}
for n, f in forms.items():
    def many(spk, w, f=f):
        return jax.lax.map(lambda x: jax.vmap(f)(x, w), spk)
    progs[n] = jax.jit(many, compiler_options=opts).lower(spk, params.w_in_pA).compile()
ref = np.asarray(progs["s @ w.T"](spk, params.w_in_pA))
for n, f in progs.items():
    out = np.asarray(f(spk, params.w_in_pA))
    ts = []
    for _ in range(2):
        t0 = time.perf_counter(); jax.block_until_ready(f(spk, params.w_in_pA)); ts.append(time.perf_counter() - t0)
    print(f"{n:16s} equal={np.array_equal(out, ref)} maxdiff={np.abs(out-ref).max():.3g} {min(ts)/(50*L)*1e6:.0f} us per lane-window")
