"""The physics' control step on (seeds, trials) = (128, 2) lanes against the same 256 lanes as one
flat axis, side by side: does the trials axis as the minor dimension cost the physics its
vectorisation? Both forms step the same states with the same commands (the lateral launch,
forward held), so their states must agree; prints the time of 100 control steps per form.

    python experiments/benchmarks/trial_axis.py 256
"""

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.benchmarks.workload import LAUNCH
from airhockey_jax.config import EnvConfig
from airhockey_jax.task.env import AirHockeyEnv, make_task

L = int(sys.argv[1]) if len(sys.argv) > 1 else 256
cfg = EnvConfig()
cfg.validate()
env = AirHockeyEnv(cfg)
task = make_task(cfg, x_m=LAUNCH.x_m, y_m=LAUNCH.y_m, speed_min_mps=LAUNCH.speed_min_mps, speed_max_mps=LAUNCH.speed_max_mps)
keys = jax.random.split(jax.random.key(0), L)
_, flat0 = jax.vmap(env.reset, (0, None))(keys, task)
opts = {"xla_cpu_use_fusion_emitters": False}


def steps(step):
    def run(s):
        return jax.lax.scan(lambda s, _: (step(s), None), s, None, length=100)[0]
    return run


one = lambda s: env.step(s, jnp.int32(1), task)[1]
flat = jax.jit(steps(jax.vmap(one)), compiler_options=opts)
pairs = jax.jit(steps(jax.vmap(jax.vmap(one))), compiler_options=opts)
paired0 = jax.tree.map(lambda x: x.reshape((L // 2, 2) + x.shape[1:]), flat0)
a, b = jax.block_until_ready(flat(flat0)), jax.block_until_ready(pairs(paired0))
same = all(np.array_equal(np.asarray(x).reshape(-1), np.asarray(y).reshape(-1))
           for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
print("states equal:", same)
for name, f, s0 in [(f"flat ({L},)", flat, flat0), (f"pairs ({L // 2}, 2)", pairs, paired0)] * 2:
    t0 = time.perf_counter()
    jax.block_until_ready(f(s0))
    dt = time.perf_counter() - t0
    print(f"{name}: {dt:.2f} s for 100 control steps, {dt / (100 * L) * 1e6:.0f} us per lane-step")
