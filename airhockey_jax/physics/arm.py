"""Kinematics and joint controller of the 3-joint planar arm (docs/facts.md §3), robot frame.

Redundancy resolution ("equal elbows"): the two distal joints bend by the same angle,
q2 = q3 = b, and the first joint points the chain at the target. With q2 = q3 = b the reach is

    |p|^2 = l1^2 + l2^2 + l3^2 + 2 (l1 l2 + l2 l3) cos b + 2 l1 l3 cos 2b,

a quadratic in cos b, so the IK is closed form, smooth and differentiable (joint velocities and
accelerations of a task-space trajectory come from `jax.jvp`). It spreads the bending over two
joints, which keeps joint speeds lowest among the simple schedules we compared, and reproduces
the reference's start posture (q = (-1.16, 1.31, 1.31) at (0.70, 0) vs the reference's
(-1.16, 1.30, 1.44) at (0.65, 0)). Targets are clipped to the annulus
[ik_min_radius_m, ik_max_radius_m] around the base, so unreachable targets never give NaN.
"""

from __future__ import annotations

import jax.numpy as jnp

from airhockey_jax.config import ArmConfig


def forward_kinematics(q: jnp.ndarray, arm: ArmConfig) -> jnp.ndarray:
    """End-effector (mallet centre) position (..., 2) in the robot frame for joints q (..., 3)."""
    theta = jnp.cumsum(q, axis=-1)
    lengths = jnp.asarray(arm.link_lengths_m)
    return jnp.stack([jnp.sum(lengths * jnp.cos(theta), -1), jnp.sum(lengths * jnp.sin(theta), -1)], -1)


def joint_positions(q: jnp.ndarray, arm: ArmConfig) -> jnp.ndarray:
    """Positions (..., 4, 2) of the base, the two distal joints and the mallet centre (robot frame)."""
    theta = jnp.cumsum(q, axis=-1)
    lengths = jnp.asarray(arm.link_lengths_m)
    links = jnp.stack([lengths * jnp.cos(theta), lengths * jnp.sin(theta)], -1)  # (..., 3, 2)
    return jnp.concatenate([jnp.zeros_like(links[..., :1, :]), jnp.cumsum(links, axis=-2)], axis=-2)


def clip_to_workspace(p: jnp.ndarray, arm: ArmConfig) -> jnp.ndarray:
    """Radially clip a target (..., 2) into the IK annulus around the base (+x for the origin)."""
    r = jnp.sqrt(jnp.sum(p**2, -1, keepdims=True) + 1e-12)
    direction = jnp.where(r > 1e-5, p / r, jnp.array([1.0, 0.0], p.dtype))
    return direction * jnp.clip(r, arm.ik_min_radius_m, arm.ik_max_radius_m)


def inverse_kinematics(p: jnp.ndarray, arm: ArmConfig) -> jnp.ndarray:
    """Joint angles (3,) placing the end effector at target p (2,) (clipped), equal-elbow branch."""
    l1, l2, l3 = arm.link_lengths_m
    p = clip_to_workspace(p, arm)
    r2 = jnp.sum(p**2)
    a = 4.0 * l1 * l3
    b = 2.0 * l2 * (l1 + l3)
    c = l1**2 + l2**2 + l3**2 - 2.0 * l1 * l3 - r2
    disc = jnp.maximum(b * b - 4.0 * a * c, 0.0)
    cos_b = jnp.clip((-b + jnp.sqrt(disc)) / (2.0 * a), -1.0 + 1e-7, 1.0 - 1e-7)
    bend = jnp.arccos(cos_b)
    psi = jnp.arctan2(l2 * jnp.sin(bend) + l3 * jnp.sin(2 * bend), l1 + l2 * cos_b + l3 * jnp.cos(2 * bend))
    q1 = jnp.arctan2(p[1], p[0]) - psi
    return jnp.stack([q1, bend, bend])


def joint_torque(
    q: jnp.ndarray,
    qd_filt: jnp.ndarray,
    q_des: jnp.ndarray,
    qd_des: jnp.ndarray,
    qdd_des: jnp.ndarray,
    mass_matrix: jnp.ndarray,
    bias: jnp.ndarray,
    arm: ArmConfig,
) -> jnp.ndarray:
    """Reference controller (docs/facts.md §3): tau = Kp (q_d - q) + Kd (qd_d - qd_f) + M(q) qdd_d + bias.

    The commanded velocity is clipped to the joint velocity limits and the torque to the
    torque limits. Arrays (3,) and M (3, 3); `joint_torque_rows` is the same on per-joint values.
    """
    rows = lambda v: [v[i] for i in range(3)]
    tau = joint_torque_rows(rows(q), rows(qd_filt), rows(q_des), rows(qd_des), rows(qdd_des),
                            [rows(mass_matrix[i]) for i in range(3)], rows(bias), arm)
    return jnp.stack(tau)


def joint_torque_rows(q, qd_filt, q_des, qd_des, qdd_des, mass_matrix, bias, arm: ArmConfig) -> list:
    """`joint_torque` on lists of per-joint values (scalars, or vectors of lanes in a kernel)."""
    tau = []
    for i in range(3):
        vmax, tmax = arm.joint_velocity_limit_radps[i], arm.torque_limit_Nm[i]
        feed_forward = mass_matrix[i][0] * qdd_des[0] + mass_matrix[i][1] * qdd_des[1] + mass_matrix[i][2] * qdd_des[2]
        t = (arm.kp_Nmprad[i] * (q_des[i] - q[i]) + arm.kd_Nmsprad[i] * (jnp.clip(qd_des[i], -vmax, vmax) - qd_filt[i])
             + feed_forward + bias[i])
        tau.append(jnp.clip(t, -tmax, tmax))
    return tau
