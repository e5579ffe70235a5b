"""The physics backends against MJX's JAX pipeline: `planar.step` (MJX's pipeline ported to this
model) against `mjx.step` itself, and the planar and Warp backends' episodes against MJX's."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from airhockey_jax.physics import planar
from airhockey_jax.physics.table import make_model, put_mjx_model
from airhockey_jax.task.env import AirHockeyEnv, play


def _cone_cfg(env_cfg, cone):
    if cone == "elliptic":
        return env_cfg
    return dataclasses.replace(env_cfg, table=dataclasses.replace(env_cfg.table, cone="pyramidal", rim_friction=1.0))


def _states(m, n_each=6, seed=0):
    """(qpos, qvel, qacc_warmstart, ctrl) batches: free motion, puck pressed into the mallet,
    into a side rim, into a goal-side rim's end by the mouth, into a table corner (a side and
    a goal-side rim at once), and the elbow past its joint limit."""
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    mallet = m.geom("mallet").id
    r_sum = m.geom_size[m.geom("puck").id, 0] + m.geom_size[mallet, 0]
    out = []
    for kind in ("free", "mallet", "side_rim", "mouth", "corner", "limit"):
        for i in range(n_each):
            q, qd = np.zeros(6), np.zeros(6)
            q[:3] = np.array([-1.16, 1.31, 1.31]) + rng.normal(0, 0.3, 3)
            qd[:3] = rng.normal(0, 2.0, 3)
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            if kind == "mallet":
                ang = rng.uniform(0, 2 * np.pi)
                q[3:5] = d.geom_xpos[mallet, :2] + (r_sum - rng.uniform(0, 4e-3)) * np.array([np.cos(ang), np.sin(ang)])
            elif kind == "side_rim":
                q[3:5] = rng.uniform(-0.9, 0.9), 0.519 - 0.0316 + rng.uniform(0, 3e-3)
            elif kind == "mouth":
                q[3:5] = 0.974 - 0.0316 + rng.uniform(1e-3, 3e-3), 0.17 + rng.uniform(-5e-3, 5e-3)
            elif kind == "corner":
                q[3:5] = 0.974 - 0.0316 + rng.uniform(0, 2e-3), -(0.519 - 0.0316 + rng.uniform(0, 2e-3))
            elif kind == "limit":
                q[1], q[3:5] = 1.8 + rng.uniform(0, 0.01), (0.3, 0.0)
            else:
                q[3:5] = rng.uniform([-0.8, -0.4], [0.8, 0.4])
            qd[3:5], qd[5] = rng.normal(0, 1.5, 2), rng.normal(0, 20.0)
            out.append((q, qd, rng.normal(0, 5.0, 6) * (i % 2), rng.uniform(-20, 20, 3)))
    return [np.stack(x) for x in zip(*out)]


@pytest.mark.parametrize("cone,grouped", [("elliptic", False), ("pyramidal", False), ("elliptic", True)])
def test_planar_step_is_mjx_step_in_float64(env_cfg, cone, grouped):
    """In float64 the port and MJX compute the same step: every stage (M(q), bias forces,
    constraint rows, warm start, Newton step, line search) to rounding, in states with each
    kind of constraint active (the cases are checked to touch); `grouped`: the CPU's form
    (`planar_kernel=xla_grouped`, the solver's parts each one XLA kernel)."""
    cfg = _cone_cfg(env_cfg, cone)
    m = make_model(cfg)
    q, qd, warm, ctrl = _states(m)
    with jax.enable_x64(True):
        mx = put_mjx_model(m, cfg.table.mjx_ls_iterations)
        pm = planar.PlanarModel.from_mj_model(m, cfg.table.mjx_ls_iterations, grouped=grouped)
        d0 = mjx.put_data(m, mujoco.MjData(m))
        ref = jax.jit(jax.vmap(lambda *a: mjx.step(mx, d0.replace(qpos=a[0], qvel=a[1], qacc_warmstart=a[2], ctrl=a[3]))))(q, qd, warm, ctrl)
        qpos, qvel, qacc, arm_mass, arm_bias = jax.jit(jax.vmap(lambda *a: planar.step(pm, *a)))(q, qd, warm, ctrl)
        full_m = jax.vmap(lambda d: mjx.full_m(mx, d))(ref)
        dist = np.asarray(ref._impl.contact.dist)
    n = len(q) // 6
    touching = (dist < 0).sum(-1)
    assert not touching[:n].any() and (touching[n : 4 * n] >= 1).all() and (touching[4 * n : 5 * n] == 2).all()
    assert ((q[5 * n :, 1] > m.jnt_range[1, 1])).all()
    assert pm.nearest_rims  # all rim pairs alike: only the nearest two are constrained
    assert qacc.dtype == jnp.float64
    np.testing.assert_allclose(arm_mass, full_m[:, :3, :3], rtol=1e-12)
    np.testing.assert_allclose(arm_bias, ref.qfrc_bias[:, :3], rtol=1e-9, atol=1e-12)
    # in numpy: a jax array's division outside the float64 context above would round to float32
    qacc, ref_qacc = np.asarray(qacc), np.asarray(ref.qacc)
    scale = 1.0 + np.abs(ref_qacc).max(-1, keepdims=True)
    np.testing.assert_allclose(qacc / scale, ref_qacc / scale, atol=1e-9)
    np.testing.assert_allclose(qvel, ref.qvel, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qpos, ref.qpos, rtol=1e-12, atol=1e-12)


# four launches under a forward stroke from step 8: two lateral shots it strikes, a shot
# straight at the arm, one off the far side rim that it misses
LAUNCH_XY = jnp.array([[1.0, 0.45], [1.0, 0.40], [1.2, 0.0], [0.9, -0.3]])
LAUNCH_V = jnp.array([[0.0, -1.2], [0.0, -1.0], [-1.0, 0.0], [-0.5, 1.5]])


def _launches(e, lanes=(0, 1, 2, 3), n_steps=50):
    """The launches `lanes` under "forward from step 8" in env `e`, one vmapped program."""
    run = lambda p, u: play(e, e.reset_to(p, u)[1], lambda o, t: (t >= 8).astype(jnp.int32), n_steps=n_steps)
    pick = jnp.asarray(lanes)
    return jax.device_get(jax.jit(jax.vmap(run))(LAUNCH_XY[pick], LAUNCH_V[pick]))


@pytest.fixture(scope="module")
def mjx_launches(mjx_env):
    """The launches in MJX's JAX pipeline: the reference the other backends meet."""
    a = _launches(mjx_env)
    assert a["success"].any(-1).tolist() == [True, True, True, False]
    return a


def test_planar_env_runs_the_jax_backends_episodes(mjx_launches, env_cfg):
    """`env.mjx_impl=planar` in float32 against MJX's JAX pipeline: the four launches follow the
    same trajectories, end at the same steps with the same outcomes."""
    a, b = mjx_launches, _launches(AirHockeyEnv(dataclasses.replace(env_cfg, mjx_impl="planar")))
    np.testing.assert_array_equal(b["valid"], a["valid"])
    np.testing.assert_array_equal(b["success"], a["success"])
    np.testing.assert_allclose(b["obs"], a["obs"], atol=2e-4)


def test_warp_backend_runs_the_jax_backends_episodes(mjx_launches, env_cfg, monkeypatch):
    """`env.mjx_impl=warp` (MJX's MuJoCo Warp kernels) against MJX's JAX pipeline: the arm's
    block of Warp's sparse M(q) is MuJoCo's, and a lateral launch struck at step 8 and the shot
    off the far side rim that the stroke misses follow the same trajectories."""
    warp = pytest.importorskip("warp")
    # Warp's CPU kernels built at -O0 (Warp's CPU default -O2), as the suite's programs compile at
    # LLVM's level 0: with an empty kernel cache (a fresh machine) the test takes about 30 s
    # instead of 41 s, and the kernels compute the same episodes (experiments/benchmarks/README.md)
    monkeypatch.setattr(warp.config, "optimization_level", 0)
    warp_env = AirHockeyEnv(dataclasses.replace(env_cfg, mjx_impl="warp", warp_max_lanes=2))
    m = warp_env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:3] = [0.4, -0.9, 1.1]
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    np.testing.assert_allclose(np.asarray(warp_env.physics.arm_mass_matrix(warp_env.physics.put_data(d))), full[:3, :3], rtol=1e-6)
    # 40 control steps: the strike's success comes at step 38 (Warp's kernels on the CPU take
    # about 5 ms a substep, most of this test)
    a, b = jax.tree.map(lambda x: x[np.array([0, 3]), :40], mjx_launches), _launches(warp_env, lanes=(0, 3), n_steps=40)
    assert a["success"].any(-1).tolist() == [True, False]
    np.testing.assert_array_equal(b["valid"], a["valid"])
    np.testing.assert_array_equal(b["success"], a["success"])
    np.testing.assert_allclose(b["obs"], a["obs"], atol=5e-4)


def _kernel_loads(jaxpr) -> int:
    """The ref reads (`get`) in the Pallas kernels of a traced program, sub-jaxprs included."""
    from jax.extend.core import subjaxprs

    return sum(eqn.primitive.name == "get" for eqn in jaxpr.eqns) + sum(_kernel_loads(j) for j in subjaxprs(jaxpr))


def test_planar_kernel_reads_loop_reaches_the_control_step_kernel(env_cfg):
    """`env.planar_kernel_reads=loop` reaches the control-step kernel: it reads the carry's 33
    rows and each substep's 9 command rows with one load a run of at most LOOP_RUN rows (in
    loops), where `rows` reads 33 + 9 (test_lanes checks that both forms read the same values)."""
    from airhockey_jax.physics import make_backend
    from airhockey_jax.physics.lanes import LOOP_RUN

    m = make_model(env_cfg)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)

    def loads(reads):
        cfg = dataclasses.replace(env_cfg, mjx_impl="planar", planar_kernel="control_step", planar_kernel_reads=reads)
        backend = make_backend(cfg, m, d)
        command = tuple(jnp.zeros((cfg.n_substeps, 3), jnp.float32) for _ in range(3))
        return _kernel_loads(jax.make_jaxpr(backend.control_step)(backend.init(d.qpos, d.qvel), jnp.zeros(3), command).jaxpr)

    runs = lambda n: -(-n // LOOP_RUN)
    assert (loads("rows"), loads("loop")) == (33 + 9, runs(33) + runs(9))


def test_planar_kernels_compute_the_xla_ops_results(env_cfg):
    """The Pallas kernels (run in Pallas's interpreter on the CPU) give the elementwise XLA
    path's results: one kernel a substep to 4 ulp (XLA compiles the solver's loops differently
    inside the interpreter's grid loop; the corner states, in contact with two rims, differ
    most), and one kernel a control step bit for bit over 12 control steps of 4 launches. The
    substep kernel reads its rows one load a row, the control-step kernel in the default's
    short loops: each `env.planar_kernel_reads` form once in a whole kernel.
    Nested vmaps fold into the kernel's lane axis as test_lanes checks for any lane function."""
    m = make_model(env_cfg)
    pm = planar.PlanarModel.from_mj_model(m, env_cfg.table.mjx_ls_iterations)
    q, qd, warm, ctrl = (jnp.asarray(a, jnp.float32) for a in _states(m, n_each=2))
    ref = jax.jit(jax.vmap(lambda *a: planar.step(pm, *a)))(q, qd, warm, ctrl)
    kernel = planar.kernel_step(pm, interpret=True, reads="rows")
    flat = jax.jit(jax.vmap(kernel))(q, qd, warm, ctrl)
    for r, f in zip(ref, flat):
        np.testing.assert_array_max_ulp(f, r, maxulp=4)

    def episodes(kernel):
        return _launches(AirHockeyEnv(dataclasses.replace(env_cfg, mjx_impl="planar", planar_kernel=kernel)), n_steps=12)

    a, b = episodes("xla"), episodes("control_step")
    assert a["valid"].all() and np.abs(a["obs"][:, -1] - a["obs"][:, 0]).max() > 0.05  # the arm and pucks moved
    for k in ("obs", "qpos_arm", "reward"):
        np.testing.assert_array_equal(b[k], a[k])
