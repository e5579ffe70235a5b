"""The table's physics step written for this model: MJX's JAX pipeline, specialised.

Modules, in the step's order: `algebra` (list-matrices with structural zeros), `model`
(`PlanarModel`, the compiled model's constants), `dynamics`, `collision`, `constraints`,
`solver`, `step` (the step on list-vectors, as arrays and as kernel rows), `backend` (the
physics backend `planar` of `physics/__init__.py`).

`step(model, qpos, qvel, qacc_warmstart, ctrl)` computes what `mjx.step` computes for the
MJCF of `physics/table.py`, with the same equations, solver and arithmetic (float32, or float64 with
jax_enable_x64), written for exactly this model: 6 planar dofs (3 arm hinges, puck slide x,
slide y, yaw) and 7 contact pairs (puck vs 6 rim capsules and vs the mallet sphere). Every
quantity is a per-lane scalar and every matrix a Python list of scalars whose structural zeros
(the arm and puck blocks of M, the rim rows' arm entries) are Python `0.0` and drop out when
traced, so under `vmap` a step is elementwise over lanes. `lanes_kernel` runs such a per-lane
function as one Pallas kernel over all lanes (one launch a substep, or a control step in
`env.py`), instead of MJX's generic pipeline of scatters, gathers, small matmuls and a
Cholesky library call (about 150 kernels a substep on a GPU). `tests/test_planar.py` checks
each stage against `mjx.step` in float64, whole episodes in float32, and the kernels.

What it computes, in MJX's order (`mujoco/mjx/_src/{smooth,constraint,solver,forward}.py`):

* kinematics of the planar chain; M(q) = sum_b m_b (r_b - a_i).(r_b - a_j) + I_b,zz over the
  bodies b distal to joints i, j (a_i the joint anchors, r_b the centres of mass); the bias
  forces by the chain's RNE at zero joint acceleration (Coriolis and centrifugal; gravity is
  along the hinge axes and normal to the slides, so it adds nothing); damping -b qd; motor
  torques clipped to ctrlrange; qacc_smooth = M^-1 (qfrc_passive - qfrc_bias + qfrc_actuator);
* collision: sphere-capsule (puck-rim) and sphere-sphere (puck-mallet) distance, point and
  frame as MJX's `collision_primitive`, for the nearest two rims and the mallet (`contacts`);
  the frame's second tangent is vertical, where no dof moves, so its rows are zero and are
  dropped (exact: they carry no force, and the pair's two friction coefficients are equal,
  which `PlanarModel` checks);
* constraint rows (joint limits, contacts; elliptic or pyramidal cone) with MJX's impedance
  d(r) from solimp, stiffness k = 1 / (d_max^2 tc^2 zeta^2) and damping b = 2 / (d_max tc)
  from solref, R = (1 - d) / d * invweight, aref = -b J qd - k d r;
* the Newton solver of `mjx._src.solver`: warm start, the Newton step on the primal cost
  0.5 (qacc - qacc_smooth)' M (qacc - qacc_smooth) + s(J qacc - aref), MJX's line search
  (its cost points, and the warm start's two contexts, run as short loops around one copy of
  their code: less to compile, the same values);
* semi-implicit Euler: qd' = qd + qacc dt, q' = q + qd' dt.
"""

from airhockey_jax.physics.planar.model import ARM_BODIES, RIMS, PlanarModel
from airhockey_jax.physics.planar.step import (
                                               STEP_IN,
                                               STEP_OUT,
                                               forward,
                                               kernel_step,
                                               pack_step_out,
                                               step,
                                               step_fields,
                                               step_rows,
                                               unpack_step_out,
)

__all__ = ["ARM_BODIES", "RIMS", "PlanarModel", "STEP_IN", "STEP_OUT", "forward", "kernel_step", "pack_step_out", "step",
           "step_fields", "step_rows", "unpack_step_out"]
