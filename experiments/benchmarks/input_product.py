"""The reservoir window's input product alone, six ways, side by side: the window's spikes
(20 x 60, random at p = 0.1 per ms) against each lane's (1020 x 60) input weights, 50 windows of
256 lanes vmapped, the sweep's CPU compile options; prints whether each form equals
`in_spikes @ w_in.T` bit for bit and its time per lane and window. The sparse forms read each
neuron's fan_in non-zero weights in ascending generator order (padded with weight 0).

    python experiments/benchmarks/input_product.py 256
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import ReservoirConfig

L = int(sys.argv[1]) if len(sys.argv) > 1 else 256
opts = {"xla_cpu_use_fusion_emitters": False}
cfg = ReservoirConfig()
params = jax.vmap(lambda k: res.init_params(k, cfg, 60))(jax.random.split(jax.random.key(0), L))
w = params.w_in_pA
order = np.argsort(np.asarray(w) == 0, axis=-1, kind="stable")[..., :cfg.fan_in]
idx, val = jnp.asarray(order, jnp.int32), jnp.asarray(np.take_along_axis(np.asarray(w), order, -1))
spk = (jax.random.uniform(jax.random.key(1), (50, L, 20, 60)) < 0.1).astype(jnp.float32)


def ordered_adds(s, w, i, v):
    g = s[:, i]  # (T, N, fan_in)
    out = g[..., 0] * v[None, :, 0]
    for k in range(1, i.shape[-1]):
        out = out + g[..., k] * v[None, :, k]
    return out


FORMS = {
    "s @ w.T": lambda s, w, i, v: s @ w.T,
    "(w @ s.T).T": lambda s, w, i, v: (w @ s.T).T,
    "einsum tj,ij": lambda s, w, i, v: jnp.einsum("tj,ij->ti", s, w),
    "multiply, sum": lambda s, w, i, v: (s[:, None, :] * w[None, :, :]).sum(-1),
    "gather, sum": lambda s, w, i, v: (s[:, i] * v[None]).sum(-1),
    "gather, ordered adds": ordered_adds,
}
progs = {}
for name, f in FORMS.items():
    def many(spk, w, i, v, f=f):
        return jax.lax.map(lambda x: jax.vmap(f)(x, w, i, v), spk)
    progs[name] = jax.jit(many, compiler_options=opts).lower(spk, w, idx, val).compile()
ref = np.asarray(progs["s @ w.T"](spk, w, idx, val))
for name, f in progs.items():
    out, ts = np.asarray(f(spk, w, idx, val)), []
    for _ in range(2):
        t0 = time.perf_counter()
        jax.block_until_ready(f(spk, w, idx, val))
        ts.append(time.perf_counter() - t0)
    print(f"{name:22s} equal={np.array_equal(out, ref)} {min(ts) / (50 * L) * 1e6:.0f} us per lane-window")
