"""A physics-free stand-in backend for the tests of the trainer's plumbing (chunks, resume,
run directories, learner variants, reports, sharding): what they check holds for any
deterministic physics, and this step compiles in a fraction of the real one's time. The real
physics is checked against MJX and plain MuJoCo in test_table, test_env and test_planar, and
learns in test_train's stationary-puck test.

Registered as `env.mjx_impl=kinematic` by conftest.py (and by test_sharding's subprocess).
"""

import jax.numpy as jnp

from airhockey_jax import physics
from airhockey_jax.physics.backend import PhysicsState, SubstepLoop


class KinematicBackend(SubstepLoop):
    """Each arm joint a unit double integrator under the controller's torque over M's diagonal
    (semi-implicit Euler at the table's timestep); the puck slides at constant velocity and
    touches nothing."""

    def physics_step(self, state: PhysicsState, tau) -> PhysicsState:
        dt = self.cfg.table.timestep_s
        qacc = jnp.concatenate([tau / jnp.diag(state.arm_mass), jnp.zeros(3)])
        qvel = state.qvel + dt * qacc
        return state.replace(qpos=state.qpos + dt * qvel, qvel=qvel, qacc_warmstart=qacc)


physics.BACKENDS.setdefault("kinematic", "kinematic:KinematicBackend")
