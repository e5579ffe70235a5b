"""A physics-free stand-in backend for the tests of the trainer's plumbing (chunks, resume,
run directories, learner variants, reports, sharding): what they check holds for any
deterministic physics, and this step compiles in a fraction of the real one's time. The real
physics is checked against MJX and plain MuJoCo in test_table, test_env and test_planar, and
learns in test_learning's stationary-puck test.

Registered as `env.mjx_impl=kinematic` when imported (tiny.py and test_config.py import it).
"""

import jax.numpy as jnp

from airhockey_jax import physics
from airhockey_jax.physics.backend import PhysicsState, SubstepLoop


class KinematicBackend(SubstepLoop):
    """Each arm joint a unit double integrator under the controller's torque over M's diagonal
    (semi-implicit Euler at the table's timestep); the puck slides under the table's linear
    damping, m dv/dt = -c v (explicit, so a puck with c dt / m > 2 blows up as MJX's does), and
    touches nothing."""

    def physics_step(self, state: PhysicsState, tau) -> PhysicsState:
        t = self.cfg.table
        dt = t.timestep_s
        puck_acc = -t.puck_damping_Nspm / t.puck_mass_kg * state.qvel[3:5]
        qacc = jnp.concatenate([tau / jnp.diag(state.arm_mass), puck_acc, jnp.zeros(1)])
        qvel = state.qvel + dt * qacc
        return state.replace(qpos=state.qpos + dt * qvel, qvel=qvel, qacc_warmstart=qacc)


physics.BACKENDS.setdefault("kinematic", "kinematic:KinematicBackend")
