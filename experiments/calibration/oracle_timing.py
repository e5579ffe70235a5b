"""Which open-loop timings can succeed at all? "Wait k control steps at home, then forward"
for puck speeds and primitive durations; lateral launch from (1.0, 0.45) m heading -90 deg.

    python experiments/calibration/oracle_timing.py

Prints, per primitive duration and speed, the wait steps k that give a success (Eq. 2) and
the episode length of the first three. An agent can at best learn a k in this window.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import EnvConfig, PrimitiveConfig
from airhockey_jax.task.env import AirHockeyEnv, play

SPEEDS_MPS = np.array([0.5, 0.7, 0.9, 1.0, 1.2, 1.5, 1.8, 2.0])
WAITS = np.arange(0, 50)

for duration_s in (0.4, 0.5, 0.6, 0.7, 0.85):
    prim = PrimitiveConfig(home_duration_s=duration_s, forward_duration_s=duration_s)
    env = AirHockeyEnv(dataclasses.replace(EnvConfig(), primitives=prim))

    def one(v, k):
        _, state = env.reset_to(jnp.array([1.0, 0.45]), jnp.array([0.0, -v]))
        traj = play(env, state, lambda obs, t: (t >= k).astype(jnp.int32))
        return traj["success"].any(), traj["valid"].sum()

    ok, length = jax.jit(jax.vmap(jax.vmap(one, (None, 0)), (0, None)))(jnp.asarray(SPEEDS_MPS, jnp.float32), jnp.asarray(WAITS))
    ok, length = np.asarray(ok), np.asarray(length)
    print(f"primitive duration {duration_s} s")
    for i, v in enumerate(SPEEDS_MPS):
        ks = WAITS[ok[i]]
        span = f"k = {ks.min()}..{ks.max()} ({ok[i].sum()} values)" if ks.size else "no k succeeds"
        print(f"  {v:.1f} m/s: {span}; lengths {length[i][ok[i]][:3].tolist()}")

# The "always forward" policy (commit at the first step) with the default primitives, per
# speed range of the paper's conditions: the local optimum an agent that cannot time falls into.
env = AirHockeyEnv(EnvConfig())


def always_forward(v):
    _, state = env.reset_to(jnp.array([1.0, 0.45]), jnp.array([0.0, -v]))
    return play(env, state, lambda obs, t: jnp.int32(1))["success"].any()


print(f"always forward, default primitives ({EnvConfig().primitives.forward_duration_s} s):")
for lo, hi in ((1.2, 1.2), (1.0, 1.5), (0.7, 0.9), (0.7, 1.2), (0.7, 1.5), (0.5, 2.0)):
    ok = jax.jit(jax.vmap(always_forward))(jnp.linspace(lo, hi, 101))
    print(f"  speed in [{lo}, {hi}] m/s: success {float(ok.mean()):.2f} (101 speeds)")
