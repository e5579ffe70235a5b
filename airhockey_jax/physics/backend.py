"""The physics backend interface and the state a substep carries to the next.

A backend steps the table's MJCF at 1 kHz with the arm's joint controller in the loop: one
`control_step` is `EnvConfig.n_substeps` substeps, each the reference controller (docs/facts.md
§3, `arm.joint_torque`) on the substep's joint command with M(q) and the bias forces of the
last forward pass, then one physics step, then the controller's velocity filter
qd_f <- k qd + (1 - k) qd_f (k = `ArmConfig.velocity_filter_new`).
"""

from __future__ import annotations

from typing import Protocol, Tuple

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from airhockey_jax.config import EnvConfig
from airhockey_jax.physics import arm as arm_lib


@chex.dataclass
class PhysicsState:
    """What a physics substep carries to the next (the rest of MuJoCo's data is recomputed by
    every step): positions, velocities, the solver's warm start, and the arm's block of M(q) and
    bias forces from the last forward pass, which the joint controller reads. Simulation time is
    not carried: nothing in the model depends on it (the primitives keep their own clock)."""

    qpos: jnp.ndarray  # (6,) arm joints rad, puck x, y m (world frame), puck yaw rad
    qvel: jnp.ndarray  # (6,) rad/s, m/s
    qacc_warmstart: jnp.ndarray  # (6,)
    arm_mass: jnp.ndarray  # (3, 3) kg m^2
    arm_bias: jnp.ndarray  # (3,) N m (Coriolis and centrifugal; gravity is along the hinge axes)


Command = Tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]  # q_d, qd_d, qdd_d, each (n_substeps, 3)


class Backend(Protocol):
    """One implementation of the table's physics step, built from `(EnvConfig, MjModel, MjData)`
    (`make_backend`)."""

    def init(self, qpos, qvel) -> PhysicsState:
        """The state at `qpos`, `qvel` with the arm at the model's start posture's M(q) and bias
        (the puck's state changes neither)."""

    def physics_step(self, state: PhysicsState, tau) -> PhysicsState:
        """One 1 kHz physics step with joint torques `tau` (3,) N m."""

    def control_step(self, state: PhysicsState, qd_filt, command: Command) -> Tuple[PhysicsState, jnp.ndarray]:
        """All substeps of a control step, controller in the loop; returns (state, qd_filt)."""


class SubstepLoop:
    """A backend's `init` and `control_step` from its `physics_step`: a `lax.scan` over the
    substeps (`EnvConfig.substep_unroll` substeps a loop iteration)."""

    def __init__(self, cfg: EnvConfig, mj_model: mujoco.MjModel, data0: mujoco.MjData):
        self.cfg, self.mj_model = cfg, mj_model
        m = np.zeros((mj_model.nv, mj_model.nv))
        mujoco.mj_fullM(mj_model, data0, m)
        f = lambda x: jax.device_put(np.asarray(x, np.float32))  # rounded to float32 on the host
        self._rest = dict(qacc_warmstart=f(data0.qacc_warmstart), arm_mass=f(m[:3, :3]), arm_bias=f(data0.qfrc_bias[:3]))

    def init(self, qpos, qvel) -> PhysicsState:
        return PhysicsState(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32), **self._rest)

    def substep(self, carry, command):
        """One substep: controller, physics step, velocity filter. carry = (state, qd_filt)."""
        state, qd_filt = carry
        arm = self.cfg.arm
        q_d, qd_d, qdd_d = command
        tau = arm_lib.joint_torque(state.qpos[:3], qd_filt, q_d, qd_d, qdd_d, state.arm_mass, state.arm_bias, arm)
        state = self.physics_step(state, tau)
        k = arm.velocity_filter_new
        return (state, k * state.qvel[:3] + (1.0 - k) * qd_filt), None

    def control_step(self, state: PhysicsState, qd_filt, command: Command):
        (state, qd_filt), _ = jax.lax.scan(self.substep, (state, qd_filt), command, unroll=self.cfg.substep_unroll)
        return state, qd_filt
