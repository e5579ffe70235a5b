import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import EnvConfig, PrimitiveConfig
from airhockey_jax.task.env import AirHockeyEnv, make_task, play

for T in (0.85, 0.6, 0.4):
    cfg = EnvConfig(primitives=PrimitiveConfig(home_duration_s=T, forward_duration_s=T))
    env = AirHockeyEnv(cfg)
    task = make_task(cfg, x_m=1.0, y_m=0.45, speed_min_mps=1.2, speed_max_mps=1.2)
    def ep(key, p):
        _, st = env.reset(key, task)
        return play(env, st, lambda o, t: jax.random.bernoulli(jax.random.fold_in(key, t), p).astype(jnp.int32), task)["success"].any()
    f = jax.jit(jax.vmap(jax.vmap(ep, (0, None)), (None, 0)))
    s = np.asarray(f(jax.random.split(jax.random.key(0), 64), jnp.array([0.5, 0.75, 0.9])))
    print(f"duration {T} s: random-policy success at P(forward)=0.5/0.75/0.9: {s.mean(1).round(3)}", flush=True)
