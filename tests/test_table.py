"""Physics of our own MJCF: plain MuJoCo vs MJX, and the reference figures of docs/facts.md §2."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from airhockey_jax.config import REFERENCE_PUCK_DAMPING_NSPM, ROBOT_BASE_WORLD_X_M, EnvConfig, TableConfig
from airhockey_jax.physics.table import make_model, put_mjx_model
from airhockey_jax.task.env import AirHockeyEnv

Q_HOME = [-1.1609919, 1.3135552, 1.3135552]


@pytest.fixture(scope="module")
def env_cfg():
    """The reference figures were measured with the reference model's puck damping (the
    default; named here so that they keep it)."""
    return EnvConfig(table=TableConfig(puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM))


@pytest.fixture(scope="module")
def env(env_cfg):
    return AirHockeyEnv(env_cfg)


def _mujoco_run(model, qpos, qvel, n, dofs=slice(3, 6)):
    """Plain-MuJoCo trajectory (step, [qpos, qvel] of `dofs`; the puck's by default)."""
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    d.qvel[:] = qvel
    out = []
    for _ in range(n):
        mujoco.mj_step(model, d)
        out.append(np.concatenate([d.qpos[dofs], d.qvel[dofs]]))
    return np.array(out)


def _mjx_run(model, qpos, qvel, n, ls_iterations=None):
    """MJX from the same model, built as the env builds it (`table.put_mjx_model`)."""
    mx = put_mjx_model(model, ls_iterations)
    d = mjx.make_data(mx).replace(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32))

    def f(d, _):
        d = mjx.step(mx, d)
        return d, jnp.concatenate([d.qpos[3:6], d.qvel[3:6]])

    return np.asarray(jax.jit(lambda d: jax.lax.scan(f, d, None, length=n)[1])(d))


def _puck_state(x, y, vx, vy):
    qpos = np.zeros(6)
    qpos[:3] = Q_HOME
    qpos[3:5] = (x, y)
    qvel = np.zeros(6)
    qvel[3:5] = (vx, vy)
    return qpos, qvel


def _bounce_ratio(traj, axis):
    """Normal speed out / in at a rim, from the steps 20 before and 30 after the reversal."""
    v = traj[:, 3 + axis]
    i = int(np.argmax(np.sign(v) != np.sign(v[0])))
    assert i > 20, "no bounce"
    # undo the free-flight decay over the 50 steps between the two samples
    return -v[i + 30] / v[i - 20] / np.exp(-0.5 * 0.050), i


def _with_table(env_cfg, **changes):
    return dataclasses.replace(env_cfg, table=dataclasses.replace(env_cfg.table, **changes))


def _pyramidal(env_cfg):
    """The pyramidal-cone table: rim friction 1 (no-slip at every angle of docs/facts.md §2's shots)."""
    return _with_table(env_cfg, cone="pyramidal", rim_friction=1.0)


@pytest.mark.parametrize("mjx_ls,cone", [(None, "elliptic"), (1, "elliptic"), (1, "pyramidal")])
def test_mjx_matches_mujoco_with_rim_bounce(env_cfg, mjx_ls, cone):
    """MJX against plain MuJoCo (its linesearch cap 4) through a rim bounce; also with MJX's
    linesearch capped at 1 iteration, the env's default (`TableConfig.mjx_ls_iterations`), and
    with the pyramidal cone."""
    model = make_model(env_cfg if cone == "elliptic" else _pyramidal(env_cfg))
    assert model.opt.ls_iterations == 4
    qpos, qvel = _puck_state(0.3, 0.2, 0.4, 1.2)
    a = _mujoco_run(model, qpos, qvel, 600)
    b = _mjx_run(model, qpos, qvel, 600, mjx_ls)
    assert np.max(a[:, 4]) > 0 > np.min(a[:, 4]), "trajectory must include a rim bounce"
    np.testing.assert_allclose(b[:, :2], a[:, :2], atol=2e-4)
    np.testing.assert_allclose(b[:, 3:5], a[:, 3:5], atol=5e-3)


def test_free_sliding_decays_with_reference_damping(env_cfg):
    model = make_model(env_cfg)
    qpos, qvel = _puck_state(-0.5, 0.0, 0.6, 0.0)
    traj = _mujoco_run(model, qpos, qvel, 1000)
    speed = np.linalg.norm(traj[:, 3:5], axis=1)
    t = np.arange(1, 1001) * 1e-3
    np.testing.assert_allclose(speed, 0.6 * np.exp(-0.5 * t), rtol=2e-3)


def test_frictionless_puck_option_keeps_its_speed():
    """The paper's "frictionless puck dynamics" (`puck_damping_Nspm=0`): free flight keeps its speed."""
    traj = _mujoco_run(make_model(EnvConfig(table=TableConfig(puck_damping_Nspm=0.0))), *_puck_state(-0.5, 0.0, 0.6, 0.0), 1000)
    np.testing.assert_allclose(np.linalg.norm(traj[:, 3:5], axis=1), 0.6, rtol=1e-9)


@pytest.mark.parametrize("cone", ["elliptic", "pyramidal"])
def test_rim_restitution_matches_reference(env_cfg, cone):
    """docs/facts.md §2: normal restitution about 0.73 at 1.2 m/s. With a tangential component the
    reference (C MuJoCo, single.xml) gives 0.465 -> 0.383 m/s and spins the puck. The pyramidal
    cone with rim friction 1 keeps both figures."""
    model = make_model(env_cfg if cone == "elliptic" else _pyramidal(env_cfg))
    qpos, qvel = _puck_state(0.3, 0.3, 0.5, 1.2)
    traj = _mujoco_run(model, qpos, qvel, 800)
    e, i = _bounce_ratio(traj, axis=1)
    assert 0.70 < e < 0.76
    np.testing.assert_allclose(traj[i + 30, 3], 0.383, atol=0.01)
    np.testing.assert_allclose(traj[i - 20, 3], 0.465, atol=0.01)


def test_no_tunnelling_up_to_5_mps(env_cfg):
    """Side rims (90 deg), the end rims off the mouth (0, 180 deg), corner shots; 1 to 5 m/s."""
    t = env_cfg.table
    mx = mjx.put_model(make_model(env_cfg))
    launches = [(s, h) for s in (1.0, 3.0, 5.0) for h in (90.0, 0.0, 180.0, 35.0, 150.0)]
    states = [_puck_state(0.0, 0.3 if h in (0.0, 180.0) else 0.0, s * np.cos(np.deg2rad(h)),
                          s * np.sin(np.deg2rad(h))) for s, h in launches]
    qpos = jnp.asarray(np.array([q for q, _ in states]), jnp.float32)
    qvel = jnp.asarray(np.array([v for _, v in states]), jnp.float32)

    def run(qpos, qvel):
        d = mjx.make_data(mx).replace(qpos=qpos, qvel=qvel)
        f = lambda d, _: (mjx.step(mx, d), d.qpos[3:5])
        return jax.lax.scan(f, d, None, length=1500)[1]

    xy = np.asarray(jax.jit(jax.vmap(run))(qpos, qvel))  # (launch, step, 2)
    x, y = xy[..., 0], xy[..., 1]
    assert np.all(np.abs(y) < t.half_width_m - t.puck_radius_m + 0.005)  # a few mm of soft contact
    off_mouth = np.abs(y) > t.goal_half_width_m
    assert np.all(np.abs(x[off_mouth]) < t.half_length_m - t.puck_radius_m + 0.005)
    assert np.all(np.abs(y).max(axis=1)[[i for i, (_, h) in enumerate(launches) if h == 90.0]] > 0.45)


def test_mallet_hit_transfers_momentum(env, env_cfg):
    """Puck at rest 1.0 m ahead; forward primitive: the puck leaves faster than the mallet came."""
    from airhockey_jax.task.env import play

    obs, state = env.reset_to(jnp.array([1.0, 0.0]), jnp.zeros(2))
    traj = jax.jit(lambda s: play(env, s, lambda o, t: jnp.int32(1)))(state)
    obs = np.asarray(traj["obs"])
    vx = obs[:, 2]
    hit = int(np.argmax(vx > 0.05))
    ee_speed = (obs[hit - 1, 4] - obs[hit - 3, 4]) / (2 * env_cfg.control_dt_s)
    assert 0.5 < ee_speed < 2.5
    # a heavy mallet on a 10 g puck: v_puck = (1 + e) v_mallet with restitution e in (0, 1)
    assert ee_speed < vx[hit + 1] < 2 * ee_speed
    assert abs(obs[hit + 1, 3]) < 0.1 * vx[hit + 1]  # head-on: no sideways kick


def test_world_and_robot_frames(env):
    obs, _ = env.reset_to(jnp.array([1.2, 0.1]), jnp.array([0.0, 0.0]))
    d = mujoco.MjData(env.mj_model)
    mujoco.mj_forward(env.mj_model, d)
    assert d.body("link_1").xpos[0] == pytest.approx(ROBOT_BASE_WORLD_X_M)  # joint 1's axis is the base
    np.testing.assert_allclose(np.asarray(obs[:2]), [1.2, 0.1], atol=1e-6)
    np.testing.assert_allclose(np.asarray(obs[4:6]), [0.70, 0.0], atol=1e-5)


def test_fused_static_bodies_keep_the_dynamics(env_cfg):
    """`fuse_static_bodies` merges the joint-less bodies (base, hand, ee, puck) into their parents:
    fewer tree levels for MJX, the same masses and trajectories (plain MuJoCo, arm swinging into
    a rim-bouncing puck's path, rounding-level differences only)."""
    mjx_cfg = dataclasses.replace(env_cfg, mjx_impl="jax")  # the unfused tree is MJX's and MuJoCo's, not planar's
    models = [make_model(_with_table(mjx_cfg, fuse_static_bodies=f)) for f in (False, True)]
    assert models[1].nbody < models[0].nbody
    np.testing.assert_allclose(sum(models[1].body_mass), sum(models[0].body_mass), rtol=1e-12)
    qpos, qvel = _puck_state(0.3, 0.2, 0.4, 1.2)
    qvel[:3] = (1.0, -1.5, 2.0)  # the arm moves too, so the fused links' inertia matters
    a, b = (_mujoco_run(m, qpos, qvel, 400, dofs=slice(0, 6)) for m in models)  # arm and puck
    np.testing.assert_allclose(b, a, atol=1e-9)


def test_goal_mouths_pass_as_the_reference_box_rims_do(env_cfg):
    """The reference's end rims are boxes ending at |y| = 0.125 m: a puck crossing the end line
    straight passes untouched for |y| < 0.125 - 0.03165 = 0.093 m, and touches the rim beyond."""
    t = env_cfg.table
    model = make_model(env_cfg)
    clear = t.goal_half_width_m - t.puck_radius_m
    for y, untouched in ((0.0, True), (clear - 0.003, True), (clear + 0.005, False)):
        traj = _mujoco_run(model, *_puck_state(0.6, y, 1.5, 0.0), 400)  # (step, [x, y, yaw, vx, vy, wyaw])
        touched = np.abs(traj[:, 4]).max() > 1e-3 or np.abs(traj[:, 5]).max() > 1e-3
        assert touched != untouched, (y, np.abs(traj[:, 4]).max())
        if untouched:
            assert traj[-1, 0] > t.half_length_m + t.rim_radius_m  # through the mouth
