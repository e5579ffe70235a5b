"""The air-hockey task as a functional environment on MuJoCo MJX (gymnax / Brax style).

    env = AirHockeyEnv(EnvConfig())
    obs, state = env.reset(key, task)
    obs, state, reward, done, info = env.step(state, action, task)

`state` (`EnvState`) and `task` (`TaskParams`) are pytrees, so both functions `vmap` over a
batch of lanes and over conditions. One `step` is one 50 Hz control step: the action
(0 = home, 1 = forward) re-plans the motion primitive if it changed, then 20 physics substeps at
1 kHz each run the joint controller on the spline's IK command for that millisecond (all 20
commands are computed first, as one batch) and step MJX (or `planar.py`'s port of its step,
`EnvConfig.mjx_impl`).

Episode end (documented in docs/model.md): success (paper Eq. 2, first case); the time limit
`EnvConfig.time_limit_s`; or the puck can no longer be reached: it left the table through a
goal mouth, or it is beyond the arm's workspace (`ik_max_radius_m` plus the contact distance),
moving away from the base and too slow to coast past the success line.
"""

from __future__ import annotations

import functools
import math

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from airhockey_jax import arm as arm_lib
from airhockey_jax import planar, primitives
from airhockey_jax.config import ROBOT_BASE_WORLD_X_M, ConfigError, EnvConfig, table_bounds_robot
from airhockey_jax.table import make_model, put_mjx_model

N_OBS = 6  # (x_p, y_p, v_x, v_y, x_ee, y_ee), robot frame
_CARRY_ROWS = planar.STEP_OUT + 3  # a substep's carry as kernel rows: `planar.pack_step_out`'s, then qd_filt


@chex.dataclass
class TaskParams:
    """Puck start distribution of one condition, robot frame (vmappable over conditions).

    Start x is uniform in [x_m - x_window_m / 2, x_m + x_window_m / 2], start y is y_m, the
    speed is uniform in [speed_min_mps, speed_max_mps] along heading_rad (0 = +x).
    """

    x_m: jnp.ndarray
    y_m: jnp.ndarray
    x_window_m: jnp.ndarray
    speed_min_mps: jnp.ndarray
    speed_max_mps: jnp.ndarray
    heading_rad: jnp.ndarray


def make_task(
    cfg: EnvConfig,
    x_m: float = 1.0,
    y_m: float = 0.0,
    x_window_m: float = 0.0,
    speed_min_mps: float = 0.0,
    speed_max_mps: float = 0.0,
    heading_rad: float = -math.pi / 2,
) -> TaskParams:
    """A validated `TaskParams`; raises `ConfigError` for a start outside the table or bad speeds."""
    x_lo, x_hi, y_lo, y_hi = table_bounds_robot(cfg.table)
    r = cfg.table.puck_radius_m
    if x_window_m < 0:
        raise ConfigError(f"x_window_m must be >= 0, got {x_window_m}")
    if speed_min_mps < 0 or speed_max_mps < 0:
        raise ConfigError(f"speeds must be >= 0, got [{speed_min_mps}, {speed_max_mps}]")
    if speed_min_mps > speed_max_mps:
        raise ConfigError(f"speed range has min > max: [{speed_min_mps}, {speed_max_mps}] m/s")
    xa, xb = x_m - x_window_m / 2, x_m + x_window_m / 2
    if not (x_lo + r <= xa and xb <= x_hi - r and y_lo + r <= y_m <= y_hi - r):
        raise ConfigError(
            f"puck start x in [{xa:.3f}, {xb:.3f}], y = {y_m:.3f} m (robot frame) is outside the table: "
            f"the puck centre must stay in x [{x_lo + r:.3f}, {x_hi - r:.3f}], y [{y_lo + r:.3f}, {y_hi - r:.3f}]"
        )
    f = lambda v: jnp.asarray(v, jnp.float32)
    return TaskParams(x_m=f(x_m), y_m=f(y_m), x_window_m=f(x_window_m), speed_min_mps=f(speed_min_mps),
                      speed_max_mps=f(speed_max_mps), heading_rad=f(heading_rad))


@chex.dataclass
class PhysicsState:
    """What a physics substep carries to the next (the rest of `mjx.Data` is recomputed by every
    `mjx.step`): positions, velocities, the solver's warm start, and the arm's block of M(q) and
    bias forces from the last forward pass, which the joint controller reads. Simulation time is
    not carried: nothing in the model depends on it (the primitives keep their own clock)."""

    qpos: jnp.ndarray  # (6,) arm joints rad, puck x, y m (world frame), puck yaw rad
    qvel: jnp.ndarray  # (6,) rad/s, m/s
    qacc_warmstart: jnp.ndarray  # (6,)
    arm_mass: jnp.ndarray  # (3, 3) kg m^2
    arm_bias: jnp.ndarray  # (3,) N m (Coriolis and centrifugal; gravity is along the hinge axes)


@chex.dataclass
class EnvState:
    physics: PhysicsState
    plan: primitives.Plan
    action: jnp.ndarray  # int32, the primitive being executed
    qd_filt: jnp.ndarray  # (3,) filtered joint velocity of the controller, rad/s
    step: jnp.ndarray  # int32, control steps since reset


class AirHockeyEnv:
    """Functional environment. Holds only the static, config-derived MJX model."""

    def __init__(self, cfg: EnvConfig):
        cfg.validate()
        platform = jax.default_backend()
        gpu = platform == "gpu"  # Pallas kernels compile for the GPU; elsewhere they run interpreted
        self.cfg = cfg = cfg.resolve(platform)
        self.mj_model = make_model(cfg)
        # the MJX backend holding the initial data (planar steps on its own but resets from MJX's JAX data)
        self.mjx_backend = "warp" if cfg.mjx_impl == "warp" else "jax"
        self.mjx_model = put_mjx_model(self.mj_model, cfg.table.mjx_ls_iterations, self.mjx_backend)
        self.planar_model = self._planar_step = self._control_kernel = None
        if cfg.mjx_impl == "planar":
            self.planar_model = pm = planar.PlanarModel.from_mj_model(self.mj_model, cfg.table.mjx_ls_iterations)
            self._planar_step = (planar.kernel_step(pm, interpret=not gpu) if cfg.planar_kernel == "substep"
                                 else functools.partial(planar.step, pm))
            if cfg.planar_kernel == "control_step":
                n_in, n_out = _CARRY_ROWS + 9 * cfg.n_substeps, _CARRY_ROWS
                self._control_kernel = planar.lanes_kernel(self._control_step_rows, n_in, n_out, interpret=not gpu)
        self.home_q = np.asarray(jax.jit(arm_lib.inverse_kinematics, static_argnums=1)(jnp.asarray(cfg.primitives.home_xy_m), cfg.arm))
        q0 = self.home_q if cfg.arm.initial_joint_pos_rad is None else np.asarray(cfg.arm.initial_joint_pos_rad)
        d = mujoco.MjData(self.mj_model)  # initial kinematics and mass matrix from plain MuJoCo
        d.qpos[:3] = q0
        mujoco.mj_forward(self.mj_model, d)
        self._data0 = self._put_data(d)
        self._targets, self._durations = primitives.targets(cfg.primitives)
        if self.mjx_backend == "warp":  # Warp keeps MuJoCo's sparse M (lower triangle by rows): its indices
            self._arm_m_rows = np.repeat(np.arange(self.mj_model.nv), self.mj_model.M_rownnz)
            self._arm_m_cols = np.asarray(self.mj_model.M_colind)

    # ------------------------------------------------------------------ reset
    def reset_to(self, puck_xy, puck_vxy):
        """Episode start with the puck at `puck_xy` (robot frame, m) moving at `puck_vxy` (m/s)."""
        puck_xy = jnp.asarray(puck_xy, jnp.float32)
        d = self._data0
        qpos = d.qpos.at[3:5].set(puck_xy - jnp.array([-ROBOT_BASE_WORLD_X_M, 0.0]))
        qvel = d.qvel.at[3:5].set(jnp.asarray(puck_vxy, jnp.float32))
        ee = arm_lib.forward_kinematics(qpos[:3], self.cfg.arm)
        state = EnvState(
            physics=self.physics_state(d.replace(qpos=qpos, qvel=qvel)),
            plan=primitives.hold(ee, self.cfg.primitives.home_duration_s),
            action=jnp.zeros((), jnp.int32),
            qd_filt=jnp.zeros(3, jnp.float32),
            step=jnp.zeros((), jnp.int32),
        )
        return self.observation(state), state

    def sample_puck(self, key, task: TaskParams):
        """Puck start (xy, vxy) drawn from the condition's distribution."""
        kx, kv = jax.random.split(key)
        x = task.x_m + (jax.random.uniform(kx) - 0.5) * task.x_window_m
        speed = jax.random.uniform(kv, minval=task.speed_min_mps, maxval=task.speed_max_mps)
        v = speed * jnp.stack([jnp.cos(task.heading_rad), jnp.sin(task.heading_rad)])
        return jnp.stack([x, task.y_m]), v

    def reset(self, key, task: TaskParams):
        return self.reset_to(*self.sample_puck(key, task))

    # ------------------------------------------------------------------- step
    def observation(self, state: EnvState) -> jnp.ndarray:
        """The paper's 6 observed variables (x_p, y_p, v_x, v_y, x_ee, y_ee), robot frame."""
        d = state.physics
        puck = d.qpos[3:5] + jnp.array([-ROBOT_BASE_WORLD_X_M, 0.0])
        ee = arm_lib.forward_kinematics(d.qpos[:3], self.cfg.arm)
        return jnp.concatenate([puck, d.qvel[3:5], ee])

    def _put_data(self, d: mujoco.MjData) -> mjx.Data:
        """`d` on the MJX backend. Warp's contact pool is shared by all lanes of a program:
        `warp_max_lanes` lanes of one contact per pair (the pairs are sphere-capsule and
        sphere-sphere, one contact each)."""
        if self.mjx_backend == "jax":
            return mjx.put_data(self.mj_model, d)
        return mjx.put_data(self.mj_model, d, impl="warp", naconmax=self.mj_model.npair * self.cfg.warp_max_lanes)

    def mjx_data(self, phys: PhysicsState, ctrl) -> mjx.Data:
        """The `mjx.Data` that `mjx.step` takes: `phys` with joint torques `ctrl` (N m) on the
        initial data's other fields, which every step recomputes."""
        return self._data0.replace(qpos=phys.qpos, qvel=phys.qvel, qacc_warmstart=phys.qacc_warmstart, ctrl=ctrl)

    def physics_state(self, data: mjx.Data) -> PhysicsState:
        """The part of `data` that the next substep needs (`PhysicsState`)."""
        return PhysicsState(qpos=data.qpos, qvel=data.qvel, qacc_warmstart=data.qacc_warmstart,
                            arm_mass=self.arm_mass_matrix(data), arm_bias=data.qfrc_bias[:3])

    def arm_mass_matrix(self, data: mjx.Data) -> jnp.ndarray:
        """The arm's (3, 3) block of the joint-space inertia matrix M(q), kg m^2."""
        if self.mjx_backend == "jax":
            return mjx.full_m(self.mjx_model, data)[:3, :3]
        low = jnp.zeros((self.mj_model.nv,) * 2).at[self._arm_m_rows, self._arm_m_cols].set(data._impl.M)
        return (low + jnp.tril(low, -1).T)[:3, :3]

    def _substep(self, carry, command):
        """One 1 kHz physics step: the joint controller tracks `command` (q_d, qd_d, qdd_d)
        with the arm's M(q) and bias forces of the last forward pass, then `mjx.step` (or its
        port `planar.step`)."""
        phys, qd_filt = carry
        arm = self.cfg.arm
        q_d, qd_d, qdd_d = command
        tau = arm_lib.joint_torque(phys.qpos[:3], qd_filt, q_d, qd_d, qdd_d, phys.arm_mass, phys.arm_bias, arm)
        if self._planar_step is not None:
            qpos, qvel, qacc, arm_mass, arm_bias = self._planar_step(phys.qpos, phys.qvel, phys.qacc_warmstart, tau)
            phys = PhysicsState(qpos=qpos, qvel=qvel, qacc_warmstart=qacc, arm_mass=arm_mass, arm_bias=arm_bias)
        else:
            phys = self.physics_state(mjx.step(self.mjx_model, self.mjx_data(phys, tau)))
        k = arm.velocity_filter_new
        qd_filt = k * phys.qvel[:3] + (1.0 - k) * qd_filt
        return (phys, qd_filt), None

    def _substep_rows(self, carry: list, command: list) -> list:
        """`_substep` on per-lane rows, planar physics (the control-step kernel's loop body):
        carry = the rows of `planar.pack_step_out` (qacc_warmstart in qacc's place), qd_filt (3);
        command = q_d, qd_d, qdd_d (3 each)."""
        arm = self.cfg.arm
        qpos, qvel, warm, mass, bias = planar.unpack_step_out(carry)
        qd_filt = carry[planar.STEP_OUT:_CARRY_ROWS]
        tau = arm_lib.joint_torque_rows(qpos[:3], qd_filt, command[0:3], command[3:6], command[6:9], mass, bias, arm)
        stepped = planar.step_fields(self.planar_model, qpos, qvel, warm, tau)
        k = arm.velocity_filter_new
        qd_filt = [k * v + (1.0 - k) * f for v, f in zip(stepped[1][:3], qd_filt)]
        return planar.pack_step_out(*stepped) + qd_filt

    def _control_step_rows(self, x_ref) -> list:
        """The control-step kernel: all substeps of a block of lanes, rows `_CARRY_ROWS` of
        carry then 9 of command per substep."""
        carry = [x_ref[i, :] for i in range(_CARRY_ROWS)]
        dtype, shape = carry[0].dtype, carry[0].shape

        def body(k, carry):
            command = [x_ref[_CARRY_ROWS + 9 * k + j, :] for j in range(9)]
            return [jnp.broadcast_to(jnp.asarray(v, dtype), shape) for v in self._substep_rows(carry, command)]

        return jax.lax.fori_loop(0, self.cfg.n_substeps, body, carry)

    def _control_step_physics(self, physics: PhysicsState, qd_filt, command):
        """All substeps of a control step as one kernel call (`env.planar_kernel=control_step`)."""
        p = physics  # the rows of `planar.pack_step_out`, qd_filt, then each substep's command
        x = jnp.concatenate([p.qpos, p.qvel, p.qacc_warmstart, p.arm_mass.reshape(9), p.arm_bias, qd_filt,
                             jnp.stack(command, axis=1).reshape(-1)])
        y = self._control_kernel(x)
        qpos, qvel, qacc, arm_mass, arm_bias = planar.unpack_step_out(y)
        physics = PhysicsState(qpos=qpos, qvel=qvel, qacc_warmstart=qacc, arm_mass=arm_mass, arm_bias=arm_bias)
        return physics, y[planar.STEP_OUT:_CARRY_ROWS]

    def joint_commands(self, plan: primitives.Plan):
        """(q_d, qd_d, qdd_d), each (n_substeps, 3), and the plan after the control step: the
        spline and its IK depend on time only, so all substeps' commands are one batch, computed
        before the physics loop (plan time advances by the timestep, summed as the loop would)."""
        times, s = [], plan.elapsed_s
        for _ in range(self.cfg.n_substeps):
            times.append(s)
            s = s + self.cfg.table.timestep_s
        command = jax.vmap(lambda t: primitives.joint_command(plan, t, self.cfg.arm))(jnp.stack(times))
        return command, plan.replace(elapsed_s=s)

    def step(self, state: EnvState, action, task: TaskParams | None = None):
        """One 50 Hz control step. Returns (obs, state, reward, done, info)."""
        del task  # the dynamics do not depend on the condition
        action = jnp.asarray(action, jnp.int32)
        new_plan = primitives.replan(state.plan, self._targets[action], self._durations[action], self.cfg.arm)
        changed = action != state.action
        plan = jax.tree.map(lambda a, b: jnp.where(changed, a, b), new_plan, state.plan)
        command, plan = self.joint_commands(plan)
        if self._control_kernel is not None:
            physics, qd_filt = self._control_step_physics(state.physics, state.qd_filt, command)
        else:
            (physics, qd_filt), _ = jax.lax.scan(
                self._substep, (state.physics, state.qd_filt), command, unroll=self.cfg.substep_unroll,
            )
        state = EnvState(physics=physics, plan=plan, action=action, qd_filt=qd_filt, step=state.step + 1)
        obs = self.observation(state)
        reward, success, dist = self.reward(obs)
        finite = jnp.all(jnp.isfinite(physics.qpos)) & jnp.all(jnp.isfinite(physics.qvel))
        done = success | (state.step >= self.cfg.max_steps) | self.unreachable(obs) | ~finite
        info = {"success": success, "distance_m": dist, "finite": finite}
        return obs, state, reward, done, info

    def reward(self, obs):
        """Paper Eq. 2: (reward, success, mallet-puck distance d)."""
        rc = self.cfg.reward
        dist = jnp.linalg.norm(obs[4:6] - obs[0:2])
        success = (obs[0] > rc.success_x_m) & (obs[2] > rc.success_vx_mps)
        reward = jnp.where(
            success, rc.success_reward,
            jnp.where(dist <= rc.contact_distance_m, rc.contact_gain_per_mps * obs[2], rc.step_penalty),
        )
        return reward, success, dist

    def unreachable(self, obs):
        """Puck in a goal, or beyond the arm's workspace, moving away and too slow to coast to success.

        Coasting with the slide damping c and puck mass m, v_x falls linearly with distance:
        v_x(x) = v_x - (c / m) (x - x_p), so it can still succeed iff
        v_x - (c / m) max(x_success - x_p, 0) > v_success.
        """
        t, rc = self.cfg.table, self.cfg.reward
        x_lo, x_hi, _, _ = table_bounds_robot(t)
        in_goal = (obs[0] < x_lo) | (obs[0] > x_hi)
        r = jnp.linalg.norm(obs[0:2])
        beyond = r > self.cfg.arm.ik_max_radius_m + rc.contact_distance_m
        moving_away = jnp.dot(obs[0:2], obs[2:4]) >= 0.0
        decay_per_s = t.puck_damping_Nspm / t.puck_mass_kg
        can_coast = obs[2] - decay_per_s * jnp.maximum(rc.success_x_m - obs[0], 0.0) > rc.success_vx_mps
        return in_goal | (beyond & moving_away & ~can_coast)


def rollout(env: AirHockeyEnv, state: EnvState, policy, task: TaskParams | None = None, n_steps: int | None = None):
    """Run `policy(obs, t) -> action` from `state` for one episode (jit-able, fixed length).

    Steps after the episode ended are frozen and masked. Returns a dict of per-step arrays:
    obs (after the step), qpos_arm (joint angles), action, reward, done, success, valid (step
    belongs to the episode), finite.
    """
    n_steps = env.cfg.max_steps if n_steps is None else n_steps
    obs0 = env.observation(state)

    def body(carry, t):
        obs, state, ended = carry
        action = policy(obs, t)
        obs2, state2, reward, done, info = env.step(state, action, task)
        keep = lambda new, old: jnp.where(ended, old, new)
        state2 = jax.tree.map(keep, state2, state)
        obs2 = keep(obs2, obs)
        out = dict(obs=obs2, qpos_arm=state2.physics.qpos[:3], action=action, reward=jnp.where(ended, 0.0, reward), done=done & ~ended,
                   success=info["success"] & ~ended, valid=~ended, finite=info["finite"] | ended)
        return (obs2, state2, ended | done), out

    _, traj = jax.lax.scan(body, (obs0, state, jnp.zeros((), bool)), jnp.arange(n_steps))
    return traj
