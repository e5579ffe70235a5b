"""Population encoder: 6 variables x 10 Gaussian-tuned regular spike generators (paper Methods).

For variable v with range [lo, hi] and n generators, centre j is c_j = lo + j (hi - lo) / (n - 1),
the tuning width sigma = width_factor (hi - lo) / (n - 1), and the rate is

    rate_j(x) = peak_rate * exp(-(clip(x, lo, hi) - c_j)^2 / (2 sigma^2)).

Spike trains are deterministic and regular, as the DYNAP-SE FPGA generators replay them: over
each control window, generator j has emitted floor(rate_j t + phase) spikes by time t.
"""

from __future__ import annotations

import math

import chex
import jax.numpy as jnp

from airhockey_jax.config import N_OBS, EncoderConfig, TableConfig
from airhockey_jax.physics.geometry import table_bounds_robot


@chex.dataclass
class EncoderParams:
    """Per-variable ranges (6,) of one condition; vmappable over conditions."""

    lo: jnp.ndarray
    hi: jnp.ndarray


def make_params(cfg: EncoderConfig, table: TableConfig, speed_max_mps: float, speed_min_mps: float = 0.0,
                heading_rad: float = -math.pi / 2) -> EncoderParams:
    """Ranges for (x_p, y_p, v_x, v_y, x_ee, y_ee): table extents and the condition's launch.

    Velocities span [-v, v] (v: velocity_range_mps, else the maximum speed, else the stationary
    range); under velocity_span "launch" a component the launch varies, speed in
    [speed_min, speed_max] along heading_rad, spans that component's launch range instead.
    """
    x_lo, x_hi, y_lo, y_hi = table_bounds_robot(table)
    if cfg.velocity_range_mps is not None:
        v = cfg.velocity_range_mps
    else:
        v = speed_max_mps if speed_max_mps > 0 else cfg.stationary_velocity_range_mps
    v_lo, v_hi = [-v, -v], [v, v]
    if cfg.velocity_span == "launch":
        for i, u in enumerate((math.cos(heading_rad), math.sin(heading_rad))):
            a, b = u * speed_min_mps, u * speed_max_mps
            if abs(b - a) > 1e-6:  # m/s: the launch varies this component
                v_lo[i], v_hi[i] = min(a, b), max(a, b)
    lo = jnp.array([x_lo, y_lo, v_lo[0], v_lo[1], x_lo, y_lo], jnp.float32)
    hi = jnp.array([x_hi, y_hi, v_hi[0], v_hi[1], x_hi, y_hi], jnp.float32)
    return EncoderParams(lo=lo, hi=hi)


def rates_hz(obs: jnp.ndarray, params: EncoderParams, cfg: EncoderConfig) -> jnp.ndarray:
    """Firing rates (6 * n,) of the generators for observation obs (6,), variable-major."""
    n = cfg.n_per_variable
    frac = jnp.linspace(0.0, 1.0, n)
    centres = params.lo[:, None] + (params.hi - params.lo)[:, None] * frac[None, :]
    sigma = cfg.width_factor * (params.hi - params.lo) / (n - 1)
    x = jnp.clip(obs, params.lo, params.hi)
    rates = cfg.peak_rate_hz * jnp.exp(-((x[:, None] - centres) ** 2) / (2.0 * sigma[:, None] ** 2))
    return rates.reshape(-1)


def spike_trains(rates: jnp.ndarray, n_steps: int, dt_s: float, phase: float) -> jnp.ndarray:
    """Regular spike counts (n_steps, n_inputs): floor(r t_{k+1} + phase) - floor(r t_k + phase)."""
    t = jnp.arange(n_steps + 1, dtype=jnp.float32) * dt_s
    cum = jnp.floor(rates[None, :] * t[:, None] + phase)
    return cum[1:] - cum[:-1]


def max_active_inputs(cfg: EncoderConfig, n_steps: int, dt_s: float) -> int:
    """At most how many of the 6 n generators spike in one window of n_steps: generator j has
    spiked by the window's end iff floor(r_j n_steps dt + phase) >= 1, i.e. r_j >= (1 - phase) /
    (n_steps dt), i.e. its centre lies within d = sigma sqrt(2 ln(peak n_steps dt / (1 - phase)))
    of the clipped value. The centres are spaced sigma / width_factor apart, so at most
    floor(2 d width_factor / sigma) + 1 of them (and at most n) per variable; a relative margin
    of 1e-3 on the rate and on d covers float32 rounding."""
    margin = 1.0 + 1e-3
    ratio = max(cfg.peak_rate_hz * n_steps * dt_s / (1.0 - cfg.phase) * margin, 1.0)
    span = 2.0 * cfg.width_factor * math.sqrt(2.0 * math.log(ratio)) * margin
    return N_OBS * min(cfg.n_per_variable, math.floor(span) + 1)


def encode(obs, params: EncoderParams, cfg: EncoderConfig, n_steps: int, dt_s: float) -> jnp.ndarray:
    """Spike counts (n_steps, 60) of one control window for observation obs."""
    return spike_trains(rates_hz(obs, params, cfg), n_steps, dt_s, cfg.phase)
