"""The air-hockey task as a functional environment on MuJoCo MJX (gymnax / Brax style).

    env = AirHockeyEnv(EnvConfig())
    obs, state = env.reset(key, task)
    obs, state, reward, done, info = env.step(state, action, task)
    episode, carry, (transitions, auxes) = rollout(env, start(env, state), act, learn, carry0, task)  # the loop

`state` (`EnvState`) and `task` (`TaskParams`) are pytrees, so both functions `vmap` over a
batch of lanes and over conditions. One `step` is one 50 Hz control step: the action
(0 = home, 1 = forward) re-plans the motion primitive if it changed, then 20 physics substeps at
1 kHz each run the joint controller on the spline's IK command for that millisecond (all 20
commands are computed first, as one batch) and step the physics backend (`physics/`,
`EnvConfig.mjx_impl`), which the env never asks about.

Episode end (documented in docs/model.md): success (paper Eq. 2, first case); the time limit
`EnvConfig.time_limit_s`; or the puck can no longer be reached: it left the table through a
goal mouth, or it is beyond the arm's workspace (`ik_max_radius_m` plus the contact distance),
moving away from the base and too slow to coast past the success line.
"""

from __future__ import annotations

import math
from typing import Tuple

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from airhockey_jax.config import ROBOT_BASE_WORLD_X_M, ConditionConfig, ConfigError, EnvConfig
from airhockey_jax.physics import arm as arm_lib
from airhockey_jax.physics import make_backend
from airhockey_jax.physics.backend import PhysicsState
from airhockey_jax.physics.geometry import check_puck_start, table_bounds_robot
from airhockey_jax.physics.table import make_model
from airhockey_jax.task import primitives
from airhockey_jax.tree import tree_where


@chex.dataclass
class TaskParams:
    """Puck start distribution of one condition, robot frame (vmappable over conditions).

    Start x is uniform in [x_m - x_window_m / 2, x_m + x_window_m / 2], start y uniform in
    [y_m - y_window_m / 2, y_m + y_window_m / 2], the speed uniform in [speed_min_mps,
    speed_max_mps] along heading_rad (0 = +x), or, where n_speeds > 0, uniform over the set
    speed_set_mps[:n_speeds] (the slots past n_speeds pad conditions to one shape).
    """

    x_m: jnp.ndarray
    y_m: jnp.ndarray
    x_window_m: jnp.ndarray
    y_window_m: jnp.ndarray
    speed_min_mps: jnp.ndarray
    speed_max_mps: jnp.ndarray
    heading_rad: jnp.ndarray
    speed_set_mps: jnp.ndarray  # (slots,) m/s
    n_speeds: jnp.ndarray  # () int32; 0: the speed range


def make_task(
    cfg: EnvConfig,
    x_m: float = 1.0,
    y_m: float = 0.0,
    x_window_m: float = 0.0,
    speed_min_mps: float = 0.0,
    speed_max_mps: float = 0.0,
    heading_rad: float = -math.pi / 2,
    y_window_m: float = 0.0,
    speeds_mps: Tuple[float, ...] = (),
    speed_slots: int = 1,
) -> TaskParams:
    """A validated `TaskParams`; raises `ConfigError` for a start outside the table or bad speeds.
    The speed set is padded to `speed_slots` entries (at least its length) so that conditions with
    sets of different lengths stack into one pytree."""
    check_puck_start(cfg.table, x_m, y_m, x_window_m, speed_min_mps, speed_max_mps, y_window_m, tuple(speeds_mps))
    f = lambda v: jnp.asarray(v, jnp.float32)
    slots = max(speed_slots, len(speeds_mps), 1)
    speed_set = list(speeds_mps) + [0.0] * (slots - len(speeds_mps))
    return TaskParams(x_m=f(x_m), y_m=f(y_m), x_window_m=f(x_window_m), y_window_m=f(y_window_m),
                      speed_min_mps=f(speed_min_mps), speed_max_mps=f(speed_max_mps), heading_rad=f(heading_rad),
                      speed_set_mps=f(speed_set), n_speeds=jnp.asarray(len(speeds_mps), jnp.int32))


def task_params(cfg: EnvConfig, condition: ConditionConfig, speed_slots: int = 1) -> TaskParams:
    """The `TaskParams` of a declared condition (`config.ConditionConfig`, heading in degrees)."""
    c = condition
    return make_task(cfg, x_m=c.x_m, y_m=c.y_m, x_window_m=c.x_window_m, speed_min_mps=c.speed_min_mps,
                     speed_max_mps=c.speed_max_mps, heading_rad=math.radians(c.heading_deg), y_window_m=c.y_window_m,
                     speeds_mps=c.speeds_mps, speed_slots=speed_slots)


@chex.dataclass
class StepInfo:
    """What a control step reports besides its reward (Eq. 2's terms)."""

    success: jnp.ndarray  # bool: Eq. 2's first case
    distance_m: jnp.ndarray  # () mallet-puck distance d of Eq. 2
    finite: jnp.ndarray  # bool: the physics state is finite
    valid_action: jnp.ndarray  # bool: the action was 0 or 1 (else the running primitive went on)
    terminated: jnp.ndarray  # bool: the episode ended for a reason other than the time limit


def physics_finite(physics: PhysicsState) -> jnp.ndarray:
    """Whether a physics state's positions and velocities are all finite."""
    return jnp.all(jnp.isfinite(physics.qpos)) & jnp.all(jnp.isfinite(physics.qvel))


def _concrete(x) -> bool:
    """Whether x is a value here (not a tracer under jit/vmap), so it can be checked now."""
    return not isinstance(x, jax.core.Tracer)


def check_action(action) -> None:
    """ValueError unless a concrete action is the scalar 0 (home) or 1 (forward); a traced one
    cannot be seen here (`AirHockeyEnv.step` flags it in `StepInfo.valid_action`)."""
    if not _concrete(action):
        return
    a = np.asarray(action)
    if a.shape != () or not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
        raise ValueError(f"action must be a scalar 0 (home) or 1 (forward), got {action!r} (shape {a.shape})")
    if not (np.isfinite(a) and float(a) in (0.0, 1.0)):
        raise ValueError(f"action must be 0 (home) or 1 (forward), got {action!r}")


def action_is_valid(action) -> jnp.ndarray:
    """Traced form of `check_action`: True where the action is 0 or 1 (an integer or a float)."""
    a = jnp.asarray(action)
    return (a == 0) | (a == 1)


@chex.dataclass
class EnvState:
    physics: PhysicsState
    plan: primitives.Plan
    action: jnp.ndarray  # int32, the primitive being executed
    qd_filt: jnp.ndarray  # (3,) filtered joint velocity of the controller, rad/s
    step: jnp.ndarray  # int32, control steps since reset


class AirHockeyEnv:
    """Functional environment. Holds only the static, config-derived model and its physics
    backend (`physics.BACKENDS[cfg.mjx_impl]`). `cfg` is a validated config: `make_train` and
    `running.experiment.build_run_config` validate theirs, a standalone env `EnvConfig.validate()`."""

    def __init__(self, cfg: EnvConfig):
        self.cfg = cfg = cfg.resolve(jax.default_backend())
        self.mj_model = make_model(cfg)
        self.home_q = np.asarray(jax.jit(arm_lib.inverse_kinematics, static_argnums=1)(jnp.asarray(cfg.primitives.home_xy_m), cfg.arm))
        q0 = self.home_q if cfg.arm.initial_joint_pos_rad is None else np.asarray(cfg.arm.initial_joint_pos_rad)
        d = mujoco.MjData(self.mj_model)  # initial kinematics and mass matrix from plain MuJoCo
        d.qpos[:3] = q0
        mujoco.mj_forward(self.mj_model, d)
        self.physics = make_backend(cfg, self.mj_model, d)
        self._qpos0, self._qvel0 = jnp.asarray(d.qpos, jnp.float32), jnp.asarray(d.qvel, jnp.float32)
        self._targets, self._durations = primitives.targets(cfg.primitives)

    # ------------------------------------------------------------------ reset
    def reset_to(self, puck_xy, puck_vxy):
        """Episode start with the puck at `puck_xy` (robot frame, m) moving at `puck_vxy` (m/s), each
        of shape (2,). Concrete values are checked (ValueError: a wrong shape, a non-finite value, a
        puck centre off the table); traced ones (under jit/vmap) cannot be, and are taken as given."""
        self._check_start(puck_xy, puck_vxy)
        puck_xy = jnp.asarray(puck_xy, jnp.float32)
        qpos = self._qpos0.at[3:5].set(puck_xy - jnp.array([-ROBOT_BASE_WORLD_X_M, 0.0]))
        qvel = self._qvel0.at[3:5].set(jnp.asarray(puck_vxy, jnp.float32))
        ee = arm_lib.forward_kinematics(qpos[:3], self.cfg.arm)
        state = EnvState(
            physics=self.physics.init(qpos, qvel),
            plan=primitives.hold(ee, self.cfg.primitives.home_duration_s),
            action=jnp.zeros((), jnp.int32),
            qd_filt=jnp.zeros(3, jnp.float32),
            step=jnp.zeros((), jnp.int32),
        )
        return self.observation(state), state

    def _check_start(self, puck_xy, puck_vxy) -> None:
        for name, v in (("puck_xy", puck_xy), ("puck_vxy", puck_vxy)):
            if _concrete(v):
                a = np.asarray(v, dtype=float) if np.ndim(v) else np.asarray([v], dtype=float)
                if a.shape != (2,):
                    raise ValueError(f"{name} must have shape (2,) (x, y in the robot frame), got shape {np.shape(v)}")
                if not np.all(np.isfinite(a)):
                    raise ValueError(f"{name} must be finite, got {list(a)}")
        if _concrete(puck_xy):
            x, y = (float(c) for c in np.asarray(puck_xy, dtype=float))
            try:
                check_puck_start(self.cfg.table, x, y)
            except ConfigError as e:
                raise ValueError(str(e)) from None

    def sample_puck(self, key, task: TaskParams):
        """Puck start (xy, vxy) drawn from the condition's distribution (the y draw from a key of
        its own, so that x and speed draw as they do without a y window)."""
        kx, kv = jax.random.split(key)
        x = task.x_m + (jax.random.uniform(kx) - 0.5) * task.x_window_m
        y = task.y_m + (jax.random.uniform(jax.random.fold_in(kx, 1)) - 0.5) * task.y_window_m
        in_range = jax.random.uniform(kv, minval=task.speed_min_mps, maxval=task.speed_max_mps)
        u = jax.random.uniform(kv)  # the same draw on [0, 1): the set's index
        pick = jnp.minimum((u * task.n_speeds).astype(jnp.int32), jnp.maximum(task.n_speeds - 1, 0))
        speed = jnp.where(task.n_speeds > 0, task.speed_set_mps[pick], in_range)
        v = speed * jnp.stack([jnp.cos(task.heading_rad), jnp.sin(task.heading_rad)])
        return jnp.stack([x, y]), v

    def reset(self, key, task: TaskParams):
        return self.reset_to(*self.sample_puck(key, task))

    # ------------------------------------------------------------------- step
    def observation(self, state: EnvState) -> jnp.ndarray:
        """The paper's 6 observed variables (x_p, y_p, v_x, v_y, x_ee, y_ee), robot frame."""
        d = state.physics
        puck = d.qpos[3:5] + jnp.array([-ROBOT_BASE_WORLD_X_M, 0.0])
        ee = arm_lib.forward_kinematics(d.qpos[:3], self.cfg.arm)
        return jnp.concatenate([puck, d.qvel[3:5], ee])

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
        """One 50 Hz control step. Returns (obs, state, reward, done, info).

        `action`: 0 (home) or 1 (forward). A concrete other value (2, -1, 0.7, NaN, an array) is a
        ValueError (`check_action`). Under jit/vmap the value cannot be seen: an action outside
        {0, 1} is then not taken (the running primitive goes on, as for an unchanged action) and
        `info.valid_action` is False, so a driver can count or mask such steps."""
        del task  # the dynamics do not depend on the condition
        check_action(action)
        valid_action = action_is_valid(action)
        action = jnp.where(valid_action, jnp.asarray(action).astype(jnp.int32), state.action)
        if self.cfg.primitives.commit:  # a running primitive keeps the arm until its end
            action = jnp.where(state.plan.elapsed_s < state.plan.duration_s, state.action, action)
        new_plan = primitives.replan(state.plan, self._targets[action], self._durations[action], self.cfg.arm)
        changed = action != state.action
        plan = tree_where(changed, new_plan, state.plan)
        command, plan = self.joint_commands(plan)
        physics, qd_filt = self.physics.control_step(state.physics, state.qd_filt, command)
        state = EnvState(physics=physics, plan=plan, action=action, qd_filt=qd_filt, step=state.step + 1)
        obs = self.observation(state)
        reward, success, dist = self.reward(obs)
        finite = physics_finite(physics)
        terminated = self._terminated(obs, success, finite)
        done = terminated | (state.step >= self.cfg.max_steps)
        return obs, state, reward, done, StepInfo(success=success, distance_m=dist, finite=finite,
                                                  valid_action=valid_action, terminated=terminated)

    def terminated(self, state: EnvState) -> jnp.ndarray:
        """Whether `state` ends the episode other than by the time limit: Eq. 2's success, the
        puck unreachable (`unreachable`) or the physics state not finite."""
        obs = self.observation(state)
        return self._terminated(obs, self.reward(obs)[1], physics_finite(state.physics))

    def _terminated(self, obs, success, finite):
        return success | self.unreachable(obs) | ~finite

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


@chex.dataclass
class Episode:
    """The task's side of an episode's loop carry: the env state and its observation, both frozen
    once the episode ended, and whether it has."""

    env: EnvState
    obs: jnp.ndarray  # (6,) the observation after the last live step
    ended: jnp.ndarray  # bool


@chex.dataclass
class Transition:
    """One control step of an episode, as learners, evaluations and figures read it. After the
    episode ended a step is not `valid`: its reward is 0, its state (obs, arm) the frozen last one."""

    obs: jnp.ndarray  # (6,) observation after the step
    action: jnp.ndarray  # int32, the action taken (0 home, 1 forward)
    reward: jnp.ndarray  # () Eq. 2's reward; 0 once ended
    done: jnp.ndarray  # bool: this step ended the episode
    valid: jnp.ndarray  # bool: the step belongs to the episode (it had not ended before)
    success: jnp.ndarray  # bool: Eq. 2's success at this step
    finite: jnp.ndarray  # bool: the step's physics is finite (True once ended)
    distance_m: jnp.ndarray  # () mallet-puck distance after the step
    qpos_arm: jnp.ndarray  # (3,) joint angles, rad
    qvel_arm: jnp.ndarray  # (3,) joint velocities, rad/s


def start(env: AirHockeyEnv, state: EnvState, obs=None) -> Episode:
    """An episode's carry at its start from `state` (`env.reset` / `env.reset_to`); `obs`: its
    observation, where the caller has it from the reset."""
    obs = env.observation(state) if obs is None else obs
    return Episode(env=state, obs=obs, ended=jnp.zeros((), bool))


def step(env: AirHockeyEnv, ep: Episode, action, task: TaskParams | None = None):
    """One control step of the episode loop: (episode, transition). Once the episode ended its
    state stays frozen and the step is masked (not valid, no reward)."""
    obs, state, reward, done, info = env.step(ep.env, action, task)
    live = ~ep.ended
    state, obs = tree_where(live, state, ep.env), jnp.where(live, obs, ep.obs)
    tr = Transition(obs=obs, action=jnp.asarray(action, jnp.int32), reward=jnp.where(live, reward, 0.0),
                    done=done & live, valid=live, success=info.success & live, finite=info.finite | ~live,
                    distance_m=info.distance_m, qpos_arm=state.physics.qpos[:3], qvel_arm=state.physics.qvel[:3])
    return Episode(env=state, obs=obs, ended=ep.ended | done), tr


def loop_step(env: AirHockeyEnv, act, learn, task: TaskParams | None = None):
    """The body of the episode loop, ((episode, carry), t) -> ((episode, carry), (transition, aux)):

        carry, action, aux = act(carry, episode, t)         # the learner decides
        episode, transition = step(env, episode, action)    # the task moves (frozen once ended)
        carry = learn(carry, transition, aux, t)            # the learner's per-step bookkeeping

    Training, evaluation, the figures' rollouts and the MLP baseline all run this body, in a
    `lax.scan` (`rollout`) or, step by step, in the trainer's auto-reset loop."""

    def body(c, t):
        ep, carry = c
        carry, action, aux = act(carry, ep, t)
        ep, tr = step(env, ep, action, task)
        return (ep, learn(carry, tr, aux, t)), (tr, aux)

    return body


def rollout(env: AirHockeyEnv, ep: Episode, act, learn=None, carry=None, task: TaskParams | None = None,
            n_steps: int | None = None):
    """One episode of `n_steps` control steps (default the time limit) as a `lax.scan` of
    `loop_step`: (last episode, last carry, (transitions, auxes) stacked over steps). Without
    `learn` the carry passes through unchanged."""
    learn = (lambda carry, tr, aux, t: carry) if learn is None else learn
    n_steps = env.cfg.max_steps if n_steps is None else n_steps
    (ep, carry), (traj, aux) = jax.lax.scan(loop_step(env, act, learn, task), (ep, carry), jnp.arange(n_steps))
    return ep, carry, (traj, aux)


def play(env: AirHockeyEnv, state: EnvState, policy, task: TaskParams | None = None, n_steps: int | None = None):
    """The transitions (stacked over steps) of `policy(obs, t) -> action` from `state`: a
    scripted policy through the one episode loop."""
    act = lambda carry, ep, t: (carry, policy(ep.obs, t), None)
    return rollout(env, start(env, state), act, task=task, n_steps=n_steps)[2][0]
