"""Does a lane's physics depend on how many lanes share its program? 40 control steps of
`env.step` (random commands) on B lanes and on their first b, one program each; prints the
first control step at which each state field of the first b lanes differs, then whether XLA
compiled `a * b + c` as a fused multiply-add (one rounding) or as two roundings.

    python experiments/benchmarks/lane_rounding.py 4 2
    XLA_FLAGS=--xla_cpu_max_isa=AVX python experiments/benchmarks/lane_rounding.py 4 2   # no FMA instructions
"""

import sys

import jax
import numpy as np

from airhockey_jax.benchmarks.workload import LAUNCH
from airhockey_jax.config import EnvConfig
from airhockey_jax.task.env import AirHockeyEnv, make_task

B, b = int(sys.argv[1]), int(sys.argv[2])
opts = {"xla_cpu_use_fusion_emitters": False}
cfg = EnvConfig()
cfg.validate()
env = AirHockeyEnv(cfg)
task = make_task(cfg, x_m=LAUNCH.x_m, y_m=LAUNCH.y_m, speed_min_mps=LAUNCH.speed_min_mps, speed_max_mps=LAUNCH.speed_max_mps)
_, s0 = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.key(0), B), task)
acts = jax.random.randint(jax.random.key(3), (40, B), 0, 2)


def steps(s, a):
    def one(s, a):
        s = jax.vmap(lambda s, a: env.step(s, a, task))(s, a)[1]
        return s, s
    return jax.lax.scan(one, s, a)[1]


f = jax.jit(steps, compiler_options=opts)
x, y = f(s0, acts), f(jax.tree.map(lambda v: v[:b], s0), acts[:, :b])
paths = [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_leaves_with_path(x)]
differing = 0
for p, u, v in zip(paths, jax.tree.leaves(x), jax.tree.leaves(y)):
    d = [t for t in range(u.shape[0]) if not np.array_equal(np.asarray(u)[t, :b], np.asarray(v)[t])]
    if d:
        differing += 1
        print(f"{p}: first differs at control step {d[0]}")
print(f"{differing} of {len(paths)} state fields differ between {B} and {b} lanes")
k = jax.random.split(jax.random.key(1), 3)
u, v, w = (jax.random.normal(kk, (64,)) for kk in k)
r = np.asarray(jax.jit(lambda u, v, w: u * v + w, compiler_options=opts)(u, v, w))
U, V, W = (np.asarray(t, np.float64) for t in (u, v, w))
print("a * b + c rounded once (FMA) in", int((r == (U * V + W).astype(np.float32)).sum()), "of 64 elements,",
      "twice in", int((r == (U * V).astype(np.float32) + W.astype(np.float32)).sum()))
