"""The reservoir window's input product alone, eight ways, side by side: the window's spikes
(20 x 60, random at p = 0.1 per ms) against each lane's (1020 x 60) input synapses, 50 windows of
256 lanes vmapped, the sweep's CPU compile options. Prints, per form, whether it equals
`in_spikes @ w_in.T` bit for bit, whether it equals the exact sum rounded once (float64 sums of
multiplicity x weight), and its time per lane and window. The sparse forms read each neuron's
fan_in non-zero weights in ascending generator order (padded with weight 0); the multiplicities
forms are `reservoir.input_current`'s (int8 x int8 -> int32) and the same in float32.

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
cfg = ReservoirConfig(input_product="multiplicities")
params = jax.vmap(lambda k: res.init_params(k, cfg, 60))(jax.random.split(jax.random.key(0), L))
w = np.asarray(params.w_in_pA)
order = np.argsort(w == 0, axis=-1, kind="stable")[..., :cfg.fan_in]
syn = {"w": params.w_in_pA, "idx": jnp.asarray(order, jnp.int32), "val": jnp.asarray(np.take_along_axis(w, order, -1)),
       "m": params.in_multiplicity, "m_f32": params.in_multiplicity.astype(jnp.float32), "w_i": params.in_weight_pA}
spk = (jax.random.uniform(jax.random.key(1), (50, L, 20, 60)) < 0.1).astype(jnp.float32)


def ordered_adds(s, p):
    g = s[:, p["idx"]]  # (T, N, fan_in)
    out = g[..., 0] * p["val"][None, :, 0]
    for k in range(1, p["idx"].shape[-1]):
        out = out + g[..., k] * p["val"][None, :, k]
    return out


FORMS = {
    "s @ w.T": lambda s, p: s @ p["w"].T,
    "multiplicities, int8": lambda s, p: res.input_current(s, params.replace(**{
        "in_multiplicity": p["m"], "in_weight_pA": p["w_i"]}), cfg),
    "multiplicities, float32": lambda s, p: (s @ p["m_f32"]) * p["w_i"],
    "(w @ s.T).T": lambda s, p: (p["w"] @ s.T).T,
    "einsum tj,ij": lambda s, p: jnp.einsum("tj,ij->ti", s, p["w"]),
    "multiply, sum": lambda s, p: (s[:, None, :] * p["w"][None, :, :]).sum(-1),
    "gather, sum": lambda s, p: (s[:, p["idx"]] * p["val"][None]).sum(-1),
    "gather, ordered adds": ordered_adds,
}
progs = {}
for name, f in FORMS.items():
    def many(spk, p, f=f):
        return jax.lax.map(lambda x: jax.vmap(f)(x, p), spk)
    progs[name] = jax.jit(many, compiler_options=opts).lower(spk, syn).compile()
ref = np.asarray(progs["s @ w.T"](spk, syn))
m64, w64 = np.asarray(params.in_multiplicity, np.float64), np.asarray(params.in_weight_pA, np.float64)
exact = (np.einsum("wltj,ljn->wltn", np.asarray(spk, np.float64), m64) * w64[None, :, None, :]).astype(np.float32)
for name, f in progs.items():
    out, ts = np.asarray(f(spk, syn)), []
    for _ in range(2):
        t0 = time.perf_counter()
        jax.block_until_ready(f(spk, syn))
        ts.append(time.perf_counter() - t0)
    print(f"{name:24s} equal={np.array_equal(out, ref)!s:5s} exact={np.array_equal(out, exact)!s:5s} "
          f"{min(ts) / (50 * L) * 1e6:.0f} us per lane-window", flush=True)
