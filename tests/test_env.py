"""Arm kinematics, primitives and the task: scripted policies, joint limits, bad parameters."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from airhockey_jax.analysis.viz import scripted_policy
from airhockey_jax.config import ConfigError, EnvConfig
from airhockey_jax.physics import arm as arm_lib
from airhockey_jax.task import primitives
from airhockey_jax.task.env import AirHockeyEnv, make_task, play


def test_ik_round_trip_over_workspace(env_cfg):
    arm = env_cfg.arm
    r = np.linspace(arm.ik_min_radius_m, arm.ik_max_radius_m, 40)
    ang = np.linspace(-1.2, 1.2, 41)
    p = np.stack(np.meshgrid(r, ang), -1).reshape(-1, 2)
    p = np.stack([p[:, 0] * np.cos(p[:, 1]), p[:, 0] * np.sin(p[:, 1])], -1)
    q = jax.vmap(lambda t: arm_lib.inverse_kinematics(t, arm))(jnp.asarray(p, jnp.float32))
    np.testing.assert_allclose(np.asarray(arm_lib.forward_kinematics(q, arm)), p, atol=2e-5)
    assert np.all(np.abs(np.asarray(q)) <= np.asarray(arm.joint_range_rad))


def test_ik_unreachable_targets_clip_without_nan(env_cfg):
    arm = env_cfg.arm
    targets = jnp.array([[1.50, 0.0], [3.0, 2.0], [0.0, 0.0], [0.05, -0.01], [-2.0, 0.1]])
    q = jax.vmap(lambda t: arm_lib.inverse_kinematics(t, arm))(targets)
    assert np.all(np.isfinite(np.asarray(q)))
    ee = np.asarray(arm_lib.forward_kinematics(q, arm))
    radius = np.linalg.norm(ee, axis=1)
    assert np.all(radius >= arm.ik_min_radius_m - 1e-5) and np.all(radius <= arm.ik_max_radius_m + 1e-5)
    # the forward target lands on the workspace boundary along its own direction
    np.testing.assert_allclose(ee[0], [arm.ik_max_radius_m, 0.0], atol=1e-5)
    # derivatives are finite too (the controller uses jvp of the IK)
    jac = jax.vmap(jax.jacfwd(lambda t: arm_lib.inverse_kinematics(t, arm)))(targets)
    assert np.all(np.isfinite(np.asarray(jac)))


def test_quintic_boundary_conditions():
    p0, v0, a0 = jnp.array([0.7, 0.0]), jnp.array([0.3, -0.1]), jnp.array([1.0, 0.5])
    p1 = jnp.array([1.3, 0.05])
    plan = primitives.quintic(p0, v0, a0, p1, 0.8)
    for s, (p, v, a) in [(0.0, (p0, v0, a0)), (0.8, (p1, 0 * p1, 0 * p1))]:
        got = primitives.task_state(plan, jnp.float32(s - 1e-6 if s else 0.0))
        np.testing.assert_allclose(np.asarray(got[0]), np.asarray(p), atol=1e-5)
        np.testing.assert_allclose(np.asarray(got[1]), np.asarray(v), atol=1e-3)
        np.testing.assert_allclose(np.asarray(got[2]), np.asarray(a), atol=2e-2)
    # held after the duration
    np.testing.assert_allclose(np.asarray(primitives.position(plan, jnp.float32(2.0))), np.asarray(p1), atol=1e-6)


def test_replan_is_continuous(env_cfg):
    plan = primitives.quintic(jnp.array([0.7, 0.0]), jnp.zeros(2), jnp.zeros(2), jnp.array([1.3, 0.0]), 0.8)
    plan = plan.replace(elapsed_s=jnp.float32(0.3))
    new = primitives.replan(plan, jnp.array([0.7, 0.0]), jnp.float32(0.8), env_cfg.arm)
    for a, b in zip(primitives.task_state(plan, plan.elapsed_s), primitives.task_state(new, new.elapsed_s)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-4)


TIMED, HOME, RANDOM, STROKES = range(4)


def _policy(obs, t, mode, lead_s):
    """The scripted policies as data, so one compiled program runs them all: forward once the
    puck is due at the centre line within lead_s (TIMED), always home, a random switch every
    step, or full strokes (25 steps forward, 25 home, ...)."""
    timed = scripted_policy(lead_s)(obs, t).astype(bool)
    rand = jax.random.bernoulli(jax.random.fold_in(jax.random.key(7), t))
    strokes = (t // 25) % 2 == 0
    return jnp.select([mode == TIMED, mode == HOME, mode == RANDOM], [timed, False, rand], strokes).astype(jnp.int32)


def _scripted(env, lanes):
    """Episodes of `lanes`, a list of (task, mode, key) run as one vmapped program per env."""
    tasks = jax.tree.map(lambda *x: jnp.stack(x), *[task for task, _, _ in lanes])
    modes = jnp.array([m for _, m, _ in lanes])
    keys = jnp.stack([k for _, _, k in lanes])

    def one(task, mode, key):
        _, state = env.reset(key, task)
        return play(env, state, lambda o, t: _policy(o, t, mode, 0.30), task)

    return jax.device_get(jax.jit(jax.vmap(one))(tasks, modes, keys))


def _lanes(traj, sl):
    return jax.tree.map(lambda x: x[sl], traj)


@pytest.fixture(scope="module")
def scripted(env, env_cfg):
    """One program: lateral launches at 1.0..1.5 m/s under timed forward, always home and random
    switching (6 each), the stationary puck under timed forward (2), and full strokes with the
    puck at rest off their path (1)."""
    moving = make_task(env_cfg, x_m=1.0, y_m=0.45, speed_min_mps=1.0, speed_max_mps=1.5)
    keys = list(jax.random.split(jax.random.key(3), 6))
    lanes = ([(moving, m, k) for m in (TIMED, HOME, RANDOM) for k in keys]
             + [(make_task(env_cfg, x_m=1.0), TIMED, k) for k in jax.random.split(jax.random.key(0), 2)]
             + [(make_task(env_cfg, x_m=1.0, y_m=0.3), STROKES, jax.random.key(1))])
    traj = _scripted(env, lanes)
    return {"timed": _lanes(traj, slice(0, 6)), "home": _lanes(traj, slice(6, 12)), "random": _lanes(traj, slice(12, 18)),
            "stationary": _lanes(traj, slice(18, 20)), "strokes": _lanes(traj, slice(20, 21))}


def test_scripted_policy_hits_moving_puck_and_home_never(scripted):
    timed, home = scripted["timed"], scripted["home"]
    assert np.asarray(timed["success"]).any(-1).all()
    assert not np.asarray(home["success"]).any()
    # an always-home episode runs to the time limit with the step penalty only
    assert np.asarray(home["valid"]).all()


def test_scripted_policy_hits_stationary_puck(scripted):
    runs = scripted["stationary"]
    success = np.asarray(runs["success"])
    assert success.any(-1).all()
    step = int(np.argmax(success[0]))
    # reward of the success step is Eq. 2's +20, and the episode ends there
    assert runs["reward"][0, step] == pytest.approx(20.0)
    assert not runs["valid"][0, step + 1:].any()


def test_linesearch_cap_leaves_the_episodes_unchanged(env_cfg, scripted):
    """The default linesearch cap of 1 iteration (speed only) gives the episodes of the model's
    cap of 4: timed strokes that hit the moving puck, mallet contact included. Checked on the
    default (planar) physics, which test_planar checks against MJX's pipeline at the cap."""
    assert env_cfg.table.mjx_ls_iterations == 1
    cfg4 = dataclasses.replace(env_cfg, table=dataclasses.replace(env_cfg.table, mjx_ls_iterations=4))
    env4 = AirHockeyEnv(cfg4)
    assert env4.physics.model.ls_iterations == 4
    task = make_task(env_cfg, x_m=1.0, y_m=0.45, speed_min_mps=1.0, speed_max_mps=1.5)
    timed4 = _scripted(env4, [(task, TIMED, k) for k in jax.random.split(jax.random.key(3), 6)])
    timed = scripted["timed"]  # the same lanes at the default cap
    assert np.asarray(timed["success"]).any(-1).all()
    np.testing.assert_array_equal(timed4["valid"], timed["valid"])
    np.testing.assert_array_equal(timed4["success"], timed["success"])
    np.testing.assert_allclose(timed4["obs"], timed["obs"], atol=1e-4)


def _stroke_joints(traj):
    """Joint angles and velocities over the first two full home <-> forward strokes."""
    assert traj["valid"][0, :100].all()  # the puck, at rest off the strokes' path, never ends it
    return traj["qpos_arm"][0, :100], traj["qvel_arm"][0, :100]


def test_joint_limits_hold_under_both_primitives(env_cfg, scripted):
    lim = np.asarray(env_cfg.arm.joint_range_rad)
    q, qd = _stroke_joints(scripted["strokes"])
    assert np.all(np.abs(q) < lim)
    # the default 0.6 s strokes exceed joint 1's reference velocity limit by about 12 % and joint
    # 2's by about 35 % (docs/model.md, "Primitives"); joint 3 stays within 5 %; the overshoot
    # stays bounded
    ratio = np.abs(qd).max(0) / np.asarray(env_cfg.arm.joint_velocity_limit_radps)
    assert env_cfg.primitives.forward_duration_s == 0.6
    assert ratio[0] < 1.2 and 1.25 < ratio[1] < 1.45 and ratio[2] < 1.05, ratio
    for name in ("timed", "home", "random"):  # timed switching, always home, random switching every step
        run = scripted[name]
        assert np.all(np.abs(run["qpos_arm"]) < lim)
        assert np.isfinite(run["obs"]).all()


def test_committed_primitives_run_to_their_end(env_cfg, scripted):
    """`primitives.commit`: under full strokes (25 steps forward, 25 home) the forward stroke is
    not cut at step 25 but runs its 0.6 s (30 control steps) to the forward target, then the
    home action takes effect; until step 25 the episode is the default's (to float32 rounding)."""
    from airhockey_jax.config import PrimitiveConfig

    cfg = dataclasses.replace(env_cfg, primitives=PrimitiveConfig(commit=True))
    committed = _scripted(AirHockeyEnv(cfg), [(make_task(cfg, x_m=1.0, y_m=0.3), STROKES, jax.random.key(1))])
    ee_x, ee_x0 = committed["obs"][0, :, 4], scripted["strokes"]["obs"][0, :, 4]
    np.testing.assert_allclose(committed["obs"][0, :25], scripted["strokes"]["obs"][0, :25], atol=1e-5)  # another program
    reach = env_cfg.arm.ik_max_radius_m  # the forward target, clipped to the workspace
    assert ee_x0[:50].max() < reach - 0.004 and ee_x0[31] < reach - 0.04  # the default turns at step 25
    assert ee_x[:50].max() > reach - 0.002 and ee_x[31] > reach - 0.005  # committed: the whole stroke
    assert ee_x[60] < env_cfg.primitives.home_xy_m[0] + 0.01  # then the home stroke, to its end


def test_085s_primitives_respect_joint_velocity_limits(env_cfg):
    """The conservative option: 0.85 s strokes stay within the reference's limits (+5 % tracking)."""
    from airhockey_jax.config import PrimitiveConfig

    slow = dataclasses.replace(env_cfg, primitives=PrimitiveConfig(home_duration_s=0.85, forward_duration_s=0.85))
    traj = _scripted(AirHockeyEnv(slow), [(make_task(slow, x_m=1.0, y_m=0.3), STROKES, jax.random.key(1))])
    _, qd = _stroke_joints(traj)
    assert np.all(np.abs(qd) < 1.05 * np.asarray(slow.arm.joint_velocity_limit_radps))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(speed_min_mps=1.5, speed_max_mps=1.0), "min > max"),
        (dict(x_m=3.0), "outside the table"),
        (dict(x_m=1.0, y_m=0.55), "outside the table"),
        (dict(x_m=0.56), "outside the table"),
        (dict(x_window_m=-0.1), "x_window_m"),
        (dict(y_window_m=-0.1), "y_window_m"),
        (dict(x_m=1.0, y_m=0.45, y_window_m=0.10), "outside the table"),  # y up to 0.50 m, the puck's edge past the rim
        (dict(speed_min_mps=-1.0, speed_max_mps=1.0), "speeds"),
        (dict(speed_min_mps=1.0, speed_max_mps=1.5, speeds_mps=(0.9, 1.2)), "must lie in"),
        (dict(speed_min_mps=1.0, speed_max_mps=1.5, speeds_mps=(1.2, float("nan"))), "finite"),
    ],
)
def test_bad_task_params_rejected(env_cfg, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        make_task(env_cfg, **kwargs)


def test_start_windows_draw_uniformly_and_leave_the_other_draws_alone(env_cfg):
    """A y window draws start y uniformly over [y_m - w/2, y_m + w/2] from a key of its own: x and
    speed draw as without it (so adding the window leaves other conditions' draws unchanged)."""
    env = AirHockeyEnv(env_cfg)
    keys = jax.random.split(jax.random.key(3), 2000)
    draw = lambda task: jax.vmap(env.sample_puck, (0, None))(keys, task)
    plain = make_task(env_cfg, x_m=1.0, y_m=0.3, x_window_m=0.1, speed_min_mps=1.0, speed_max_mps=1.5)
    windowed = make_task(env_cfg, x_m=1.0, y_m=0.3, x_window_m=0.1, speed_min_mps=1.0, speed_max_mps=1.5, y_window_m=0.1)
    (xy0, v0), (xy1, v1) = draw(plain), draw(windowed)
    np.testing.assert_array_equal(np.asarray(xy0[:, 0]), np.asarray(xy1[:, 0]))
    np.testing.assert_array_equal(np.asarray(v0), np.asarray(v1))
    np.testing.assert_array_equal(np.asarray(xy0[:, 1]), np.float32(0.3))  # exactly y_m without a window
    y = np.asarray(xy1[:, 1])
    assert 0.25 <= y.min() < 0.26 and 0.34 < y.max() <= 0.35  # the whole window, nothing beyond it
    assert abs(np.mean(y) - 0.3) < 0.003 and abs(np.std(y) - 0.1 / np.sqrt(12)) < 0.002
    assert abs(np.corrcoef(y, np.asarray(xy1[:, 0]))[0, 1]) < 0.1  # independent of the x draw


def test_speed_set_draws_each_speed_equally_and_a_range_draws_as_before(env_cfg):
    """A speed set draws only its speeds, each about equally often, along the heading; a set padded
    to more slots draws the same; a range draws exactly `uniform(key, min, max)`, the draw it had
    before sets existed (so runs of range conditions keep their episodes)."""
    env = AirHockeyEnv(env_cfg)
    keys = jax.random.split(jax.random.key(5), 3000)
    draw = lambda task: jax.vmap(env.sample_puck, (0, None))(keys, task)
    speeds = (0.9, 1.0, 1.1, 1.2, 1.4, 1.5)
    kw = dict(x_m=0.91, y_m=-0.30, speed_min_mps=0.9, speed_max_mps=1.5, heading_rad=np.pi / 2)
    _, v = draw(make_task(env_cfg, speeds_mps=speeds, **kw))
    _, v_padded = draw(make_task(env_cfg, speeds_mps=speeds, speed_slots=9, **kw))
    np.testing.assert_array_equal(np.asarray(v), np.asarray(v_padded))
    assert np.abs(np.asarray(v[:, 0])).max() < 1e-6  # along +y
    values, counts = np.unique(np.asarray(v[:, 1]), return_counts=True)
    np.testing.assert_allclose(values, speeds, rtol=1e-6)
    assert counts.min() > 0.8 * 500 and counts.max() < 1.2 * 500
    _, v_range = draw(make_task(env_cfg, **kw))
    kv = jax.vmap(lambda k: jax.random.split(k)[1])(keys)
    expected = jax.vmap(lambda k: jax.random.uniform(k, minval=0.9, maxval=1.5))(kv)
    np.testing.assert_array_equal(np.asarray(v_range[:, 1]), np.asarray(expected * jnp.sin(jnp.float32(np.pi / 2))))


def test_negative_time_limit_rejected():
    """Where a program is built from it (make_train validates its config once)."""
    from airhockey_jax.config import TrainConfig
    from airhockey_jax.train import make_train

    with pytest.raises(ConfigError, match="time_limit_s"):
        make_train(TrainConfig(env=EnvConfig(time_limit_s=-1.0)))


def test_the_env_refuses_actions_and_starts_it_can_see_and_flags_those_it_cannot():
    import kinematic  # noqa: F401  (registers env.mjx_impl=kinematic: the check is the env's, not the physics')

    env = AirHockeyEnv(EnvConfig(mjx_impl="kinematic"))
    obs, state = env.reset_to([1.0, 0.0], [0.0, 0.0])
    for bad in (2, -1, 0.7, float("nan"), [0, 1], "1"):
        with pytest.raises(ValueError, match="action must be"):
            env.step(state, bad)
    for xy, vxy, match in (([5.0, 5.0], [0.0, 0.0], "outside the table"), ([1.0], [0.0, 1.0], r"shape \(2,\)"),
                           ([1.0, 0.0], [0.0, 1.0, 2.0], r"puck_vxy must have shape"),
                           ([1.0, float("nan")], [0.0, 0.0], "finite")):
        with pytest.raises(ValueError, match=match):
            env.reset_to(xy, vxy)
    step = jax.jit(env.step)
    _, moved, _, _, info = step(state, jnp.int32(1))
    assert bool(info.valid_action) and int(moved.action) == 1
    for bad in (2, -1):  # under jit: no third action, the running primitive goes on, and the step says so
        _, held, _, _, info = step(moved, jnp.int32(bad))
        assert not bool(info.valid_action) and int(held.action) == 1
    _, held, _, _, info = jax.jit(env.step)(moved, jnp.float32(0.7))
    assert not bool(info.valid_action) and int(held.action) == 1
    _, home, _, _, info = jax.jit(env.step)(moved, jnp.float32(0.0))
    assert bool(info.valid_action) and int(home.action) == 0
