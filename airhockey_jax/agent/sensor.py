"""The observation model between the table and the encoder: sensor noise and latency.

The paper's observations are exact and immediate; its conclusion names real-world sensor noise
as future work. Per condition (lane values of one program): the puck's observed position and
velocity carry independent Gaussian noise of std `position_noise_m` and `velocity_noise_mps`
(the end effector's position, from the joint encoders, is exact), and the agent sees the
observation of `delay_steps` control steps ago (the episode's first observation before that):

    seen_t = obs_{max(t - d, 0)} + [n_x, n_y, n_vx, n_vy, 0, 0],  n ~ N(0, sigma^2) per step.

Whether the model runs at all is static (`config.SensorConfig`, from the run's conditions): with no
condition noisy or delayed the agent reads the observation itself, and the programs are those of
a run without this module.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from airhockey_jax.config import N_OBS, SensorConfig


@chex.dataclass
class SensorParams:
    """One condition's observation model (vmappable over lanes)."""

    position_noise_m: jnp.ndarray
    velocity_noise_mps: jnp.ndarray
    delay_steps: jnp.ndarray  # int32, <= SensorConfig.max_delay_steps


def make_params(position_noise_m: float = 0.0, velocity_noise_mps: float = 0.0, delay_steps: int = 0) -> SensorParams:
    return SensorParams(position_noise_m=jnp.float32(position_noise_m), velocity_noise_mps=jnp.float32(velocity_noise_mps),
                        delay_steps=jnp.int32(delay_steps))


def reset(obs, cfg: SensorConfig) -> jnp.ndarray:
    """The history (max_delay + 1, 6) at an episode start: the first observation throughout."""
    return jnp.broadcast_to(obs, (cfg.max_delay_steps + 1, N_OBS))


def observe(history, obs, params: SensorParams, key, cfg: SensorConfig):
    """(history with obs pushed, what the agent sees): the observation delay_steps ago, noisy."""
    history = jnp.concatenate([obs[None], history[:-1]])
    seen = history[params.delay_steps]
    if cfg.noisy:
        std = jnp.stack([params.position_noise_m] * 2 + [params.velocity_noise_mps] * 2 + [jnp.zeros(())] * 2)
        seen = seen + std * jax.random.normal(key, (N_OBS,))
    return history, seen
