"""Encoder rates and spike trains against hand-computed values."""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
import pytest

from airhockey_jax.agent import encoder as enc
from airhockey_jax.config import ConfigError, EncoderConfig, TableConfig

CFG = EncoderConfig()
TABLE = TableConfig()


def _params(vmax=1.5):
    return enc.make_params(CFG, TABLE, vmax)


def test_ranges_follow_table_and_condition_speed():
    p = _params(0.9)
    np.testing.assert_allclose(np.asarray(p.lo), [0.536, -0.519, -0.9, -0.9, 0.536, -0.519], atol=1e-6)
    np.testing.assert_allclose(np.asarray(p.hi), [2.484, 0.519, 0.9, 0.9, 2.484, 0.519], atol=1e-6)
    # a stationary condition uses the fixed range of at-rest conditions
    np.testing.assert_allclose(np.asarray(_params(0.0).hi[2]), CFG.stationary_velocity_range_mps)


def test_launch_span_covers_the_launch_component_only():
    cfg = dataclasses.replace(CFG, velocity_span="launch")
    p = enc.make_params(cfg, TABLE, 1.5, 0.7, math.radians(-90.0))
    # v_y over the launch's [-1.5, -0.7]; v_x, which a lateral launch does not vary, keeps [-1.5, 1.5]
    np.testing.assert_allclose(np.asarray(p.lo[2:4]), [-1.5, -1.5], atol=1e-6)
    np.testing.assert_allclose(np.asarray(p.hi[2:4]), [1.5, -0.7], atol=1e-6)
    # a constant-speed launch varies no component: the symmetric ranges
    q = enc.make_params(cfg, TABLE, 1.2, 1.2, math.radians(-90.0))
    np.testing.assert_allclose(np.asarray(q.hi[2:4]), [1.2, 1.2], atol=1e-6)
    with pytest.raises(ConfigError, match="velocity_span"):
        dataclasses.replace(CFG, velocity_span="wide").validate()


def test_rates_hand_computed():
    p = _params(1.5)
    spacing_x = (2.484 - 0.536) / 9  # 0.216444 m
    x_at_centre_3 = 0.536 + 3 * spacing_x
    x_between_5_6 = 0.536 + 5.5 * spacing_x
    obs = jnp.array([x_at_centre_3, 0.0, 1.5 / 9 * 0.5, -5.0, x_between_5_6, 0.519], jnp.float32)
    r = np.asarray(enc.rates_hz(obs, p, CFG)).reshape(6, 10)
    # at a centre: the peak rate, and exp(-1/2) of it one spacing away
    assert r[0, 3] == np.float32(140.0) or abs(r[0, 3] - 140.0) < 1e-3
    np.testing.assert_allclose(r[0, [2, 4]], 140.0 * math.exp(-0.5), rtol=1e-4)
    # half way between two centres: both at exp(-1/8) of the peak
    np.testing.assert_allclose(r[4, [5, 6]], 140.0 * math.exp(-1 / 8), rtol=1e-4)
    # y = 0 lies half way between centres 4 and 5 of [-0.519, 0.519]
    np.testing.assert_allclose(r[1, [4, 5]], 140.0 * math.exp(-1 / 8), rtol=1e-4)
    # v_y = -5 m/s is outside [-1.5, 1.5]: clipped, the edge generator fires at its peak
    np.testing.assert_allclose(r[3, 0], 140.0, rtol=1e-6)
    # y = 0.519 at the top edge
    np.testing.assert_allclose(r[5, 9], 140.0, rtol=1e-6)
    # v_x = half a spacing above 0 (centres at +-1/6 m/s spacing...): check one value by formula
    centres = np.linspace(-1.5, 1.5, 10)
    sigma = 3.0 / 9
    np.testing.assert_allclose(r[2], 140 * np.exp(-((1.5 / 18) - centres) ** 2 / (2 * sigma**2)), rtol=1e-4)


def test_regular_spike_train_hand_computed():
    # 140 Hz over 20 ms with phase 0.5: floor(0.14 k + 0.5) steps up at k = 4, 11, 18 ms,
    # i.e. spikes in the 1 ms bins 3, 10 and 17.
    trains = np.asarray(enc.spike_trains(jnp.array([140.0, 0.0, 1000.0, 25.0]), 20, 1e-3, 0.5))
    assert trains.shape == (20, 4)
    np.testing.assert_array_equal(np.flatnonzero(trains[:, 0]), [3, 10, 17])
    assert trains[:, 1].sum() == 0
    assert trains[:, 2].sum() == 20  # one spike every ms at 1 kHz
    # 25 Hz for 20 ms: 0.5 expected spikes; floor(0.025 k + 0.5) reaches 1 at k = 20
    np.testing.assert_array_equal(np.flatnonzero(trains[:, 3]), [19])
    # deterministic: the same window twice gives the same train
    np.testing.assert_array_equal(trains, np.asarray(enc.spike_trains(jnp.array([140.0, 0.0, 1000.0, 25.0]), 20, 1e-3, 0.5)))


@pytest.mark.parametrize("patch", [{}, {"peak_rate_hz": 1000.0, "width_factor": 0.5}, {"phase": 0.0, "width_factor": 1.7},
                                   {"n_per_variable": 5, "peak_rate_hz": 60.0}])
def test_max_active_inputs_bounds_every_window(patch):
    """`max_active_inputs` against brute force: the inputs that spike in a 20 ms window, for each
    variable's value on a fine grid over its range and beyond it (clipped), never exceed the bound,
    and some value reaches it per variable (the bound is tight)."""
    cfg = dataclasses.replace(CFG, **patch)
    p = enc.make_params(cfg, TABLE, 1.5)
    grid = np.linspace(-0.05, 1.05, 4001)[:, None]  # fractions of each range
    obs = jnp.asarray(np.asarray(p.lo) + grid * np.asarray(p.hi - p.lo), jnp.float32)
    spikes = np.stack([np.asarray(enc.encode(o, p, cfg, 20, 1e-3)) for o in obs[::8]] +
                      [np.asarray(enc.encode(o, p, cfg, 20, 1e-3)) for o in obs[1::8]])
    per_variable = (spikes.sum(1) > 0).reshape(len(spikes), 6, cfg.n_per_variable).sum(-1)  # (windows, 6)
    bound = enc.max_active_inputs(cfg, 20, 1e-3)
    assert bound % 6 == 0 and per_variable.max() * 6 == bound
