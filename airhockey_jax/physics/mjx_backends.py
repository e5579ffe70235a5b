"""MJX's own physics step as backends: its JAX pipeline (`jax`) and its MuJoCo Warp kernels
(`warp`), on the MJX model of `table.put_mjx_model`."""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from airhockey_jax.config import EnvConfig
from airhockey_jax.physics import import_mjx
from airhockey_jax.physics.backend import PhysicsState, SubstepLoop
from airhockey_jax.physics.table import put_mjx_model

mjx = import_mjx()


class MjxBackend(SubstepLoop):
    """`mjx.step` on MJX's JAX pipeline; the line search capped at `TableConfig.mjx_ls_iterations`."""

    impl = "jax"

    def __init__(self, cfg: EnvConfig, mj_model: mujoco.MjModel, data0: mujoco.MjData):
        super().__init__(cfg, mj_model, data0)
        self.mjx_model = put_mjx_model(mj_model, cfg.table.mjx_ls_iterations, self.impl)
        self._data0 = self.put_data(data0)

    def put_data(self, d: mujoco.MjData) -> mjx.Data:
        """`d` as this backend's `mjx.Data`."""
        return mjx.put_data(self.mj_model, d)

    def arm_mass_matrix(self, data: mjx.Data) -> jnp.ndarray:
        """The arm's (3, 3) block of the joint-space inertia matrix M(q), kg m^2."""
        return mjx.full_m(self.mjx_model, data)[:3, :3]

    def mjx_data(self, state: PhysicsState, ctrl) -> mjx.Data:
        """The `mjx.Data` that `mjx.step` takes: `state` with joint torques `ctrl` (N m) on the
        initial data's other fields, which every step recomputes."""
        return self._data0.replace(qpos=state.qpos, qvel=state.qvel, qacc_warmstart=state.qacc_warmstart, ctrl=ctrl)

    def physics_step(self, state: PhysicsState, tau) -> PhysicsState:
        data = mjx.step(self.mjx_model, self.mjx_data(state, tau))
        return PhysicsState(qpos=data.qpos, qvel=data.qvel, qacc_warmstart=data.qacc_warmstart,
                            arm_mass=self.arm_mass_matrix(data), arm_bias=data.qfrc_bias[:3])


class WarpBackend(MjxBackend):
    """`mjx.step` on MJX's MuJoCo Warp kernels (package `warp-lang`), with the model's own
    solver options. Warp keeps MuJoCo's sparse M (lower triangle by rows)."""

    impl = "warp"

    def __init__(self, cfg: EnvConfig, mj_model: mujoco.MjModel, data0: mujoco.MjData):
        self._m_rows = np.repeat(np.arange(mj_model.nv), mj_model.M_rownnz)
        self._m_cols = np.asarray(mj_model.M_colind)
        super().__init__(cfg, mj_model, data0)

    def put_data(self, d: mujoco.MjData) -> mjx.Data:
        """`d` on Warp. Its contact pool is shared by all lanes of a program: `warp_max_lanes`
        lanes of one contact per pair (the pairs are sphere-capsule and sphere-sphere, one
        contact each)."""
        return mjx.put_data(self.mj_model, d, impl="warp", naconmax=self.mj_model.npair * self.cfg.warp_max_lanes)

    def arm_mass_matrix(self, data: mjx.Data) -> jnp.ndarray:
        low = jnp.zeros((self.mj_model.nv,) * 2).at[self._m_rows, self._m_cols].set(data._impl.M)
        return (low + jnp.tril(low, -1).T)[:3, :3]
