"""The gymnax environment: the same episodes as the task's own interface, its spaces, its errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnax.environments import environment, spaces
from tiny import BIT_FOR_BIT

from airhockey_jax.analysis.viz import scripted_policy
from airhockey_jax.config import ConfigError
from airhockey_jax.physics.geometry import table_bounds_robot
from airhockey_jax.task.gymnax_env import condition_config, env_params, make
from airhockey_jax.tree import tree_where

LANES, STEPS = 8, 100  # lanes 0-3 the speed range, 4-7 pucks sent at the robot's goal
RANDOM = np.array([1, 1, 0, 0, 1, 1, 0, 0], bool)  # else the scripted strike (forward 0.3 s before the puck is due)


def _actions(obs, rand_t):
    scripted = jax.vmap(scripted_policy(0.3), (0, None))(obs, 0)
    return jnp.where(RANDOM, rand_t, scripted)


@pytest.fixture(scope="module")
def episodes():
    """One program drives the lanes through gymnax's `reset` / `step` (its auto-reset) and,
    beside it, through the task's `AirHockeyEnv.reset` / `step` with the reset written out here:
    a new start from the second half of the step's key once `done`."""
    env, params = make("speed_0.7-1.2", time_limit_s=1.0)  # 50 control steps: time limits within 100 steps
    goal = env_params(env.cfg, condition_config({"like": "speed_1.0-1.5", "name": "at_goal", "heading_deg": 144.0}))
    lanes = jax.tree.map(lambda a, b: jnp.stack([a] * 4 + [b] * 4), params, goal)
    sim = env.sim
    k0, k_rand, k_steps = jax.random.split(jax.random.key(3), 3)
    reset_keys = jax.random.split(k0, LANES)
    step_keys = jax.random.split(k_steps, (STEPS, LANES))
    rand = jax.random.bernoulli(k_rand, 0.5, (STEPS, LANES)).astype(jnp.int32)

    def gymnax_driver():
        obs, st = jax.vmap(env.reset)(reset_keys, lanes)

        def body(c, x):
            obs, st = c
            keys, r = x
            a = _actions(obs, r)
            obs, st, rew, term, trunc, info = jax.vmap(env.step)(keys, st, a, lanes)
            return (obs, st), (obs, a, rew, term, trunc, info["final_observation"], info["success"], info["valid_action"])

        return (obs,) + jax.lax.scan(body, (obs, st), (step_keys, rand))[1]

    def task_driver():
        obs, s = jax.vmap(sim.reset)(reset_keys, lanes.task)

        def body(c, x):
            obs, s = c
            keys, r = x
            a = _actions(obs, r)
            o, s2, rew, done, info = jax.vmap(sim.step)(s, a, lanes.task)
            o_re, s_re = jax.vmap(lambda k, task: sim.reset(jax.random.split(k)[1], task))(keys, lanes.task)
            s_next = jax.vmap(tree_where)(done, s_re, s2)
            o_next = jnp.where(done[:, None], o_re, o)
            return (o_next, s_next), (o_next, a, rew, done, o, info.success, info.terminated)

        return (obs,) + jax.lax.scan(body, (obs, s), (step_keys, rand))[1]

    g, t = jax.jit(lambda: (gymnax_driver(), task_driver()), compiler_options=BIT_FOR_BIT)()
    return env, params, jax.device_get(g), jax.device_get(t)


def test_both_interfaces_give_the_same_episodes(episodes):
    env, params, g, t = episodes
    g_obs0, g_obs, g_a, g_rew, g_term, g_trunc, g_final, g_success, g_valid = g
    t_obs0, t_obs, t_a, t_rew, t_done, t_final, t_success, t_terminated = t
    assert isinstance(env, environment.Environment)
    np.testing.assert_array_equal(g_obs0, t_obs0)
    np.testing.assert_array_equal(g_a, t_a)
    np.testing.assert_allclose(g_obs, t_obs, rtol=0, atol=1e-6)
    np.testing.assert_allclose(g_final, t_final, rtol=0, atol=1e-6)
    np.testing.assert_allclose(g_rew, t_rew, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(g_term | g_trunc, t_done)
    np.testing.assert_array_equal(g_term, t_terminated)  # terminated: the task's own ends, not the time limit
    np.testing.assert_array_equal(g_success, t_success)
    assert g_valid.all()
    # the drive covers every kind of end: successes, time limits alone, and the other terminations
    assert g_success.any() and (g_trunc & ~g_term).any() and (g_term & ~g_success).any()
    assert (g_term | g_trunc).sum() > LANES  # auto-reset: lanes play several episodes
    # the scripted lanes strike: they win more of their episodes than the random ones
    ends = g_term | g_trunc
    win = lambda lanes: g_success[:, lanes].sum() / ends[:, lanes].sum()
    assert win(~RANDOM) > win(RANDOM)


def test_declared_spaces_hold_every_observation(episodes):
    env, params, g, _ = episodes
    obs_space, act_space = env.observation_space(params), env.action_space(params)
    assert isinstance(act_space, spaces.Discrete) and act_space.n == 2 and env.num_actions == 2
    assert isinstance(obs_space, spaces.Box) and obs_space.shape == (6,)
    for obs in (g[0], g[1], g[6]):  # first, post-step (reset where done) and final observations
        o = obs.reshape(-1, 6)
        assert o.dtype == np.float32
        assert np.asarray(jax.vmap(obs_space.contains)(jnp.asarray(o))).all()
    low, high = np.asarray(obs_space.low), np.asarray(obs_space.high)
    # the bounds: the table (x widened by one control step at the speed bound), the arm's reach
    x_lo, x_hi, _, _ = table_bounds_robot(env.cfg.table)
    dx = high[2] * env.cfg.control_dt_s
    assert low[0] == pytest.approx(x_lo - dx) and high[0] == pytest.approx(x_hi + dx)
    assert low[1] == pytest.approx(-env.cfg.table.half_width_m) and high[1] == pytest.approx(env.cfg.table.half_width_m)
    assert high[4] == pytest.approx(env.cfg.arm.reach_m) and 2.0 < high[2] < 20.0
    assert env.default_params.max_steps_in_episode == params.max_steps_in_episode == 50


def test_make_refuses_bad_input_before_compiling():
    with pytest.raises(ConfigError, match="unknown condition 'speed_9'"):
        make("speed_9")
    with pytest.raises(ConfigError, match="unknown config key"):
        make("stationary", time_limit=1.0)
    with pytest.raises(ConfigError, match="time_limit_s must be positive"):
        make("stationary", time_limit_s=-1.0)
    with pytest.raises(ConfigError, match="off the table|outside|table"):
        make({"name": "off", "x_m": 5.0, "y_m": 5.0})
    with pytest.raises(ConfigError, match="declared name or a mapping"):
        make(3)


def test_without_gymnax_the_import_names_the_extra():
    """Where gymnax is not installed, importing the env says which extra installs it."""
    import subprocess
    import sys

    code = "import sys; sys.modules['gymnax'] = None\ntry:\n    import airhockey_jax.task.gymnax_env\nexcept ImportError as e:\n    print(e)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert 'needs gymnax: pip install -e ".[gymnax]"' in out
