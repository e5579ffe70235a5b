"""Motion primitives: task-space quintic splines to the home and forward targets (paper Methods).

A primitive is re-planned whenever the action changes (`PrimitiveConfig.commit`: once the
running one has ended), from the current *commanded* state
(position, velocity, acceleration) to the action's target at rest, over the primitive's
duration: a quintic has exactly these six boundary conditions and gives a smooth, bell-shaped
velocity profile. After its duration the plan holds the target. Joint commands follow from the
IK (`arm.inverse_kinematics`) and its derivatives along the spline.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp

from airhockey_jax.config import ArmConfig, PrimitiveConfig
from airhockey_jax.physics import arm as arm_lib


@chex.dataclass
class Plan:
    """Quintic p(s) = sum_k coef[k] s^k for s in [0, duration_s], then held; elapsed_s is s."""

    coef: jnp.ndarray  # (6, 2) m / s^k
    duration_s: jnp.ndarray  # ()
    elapsed_s: jnp.ndarray  # ()


def quintic(p0, v0, a0, p1, duration_s) -> Plan:
    """Plan from (p0, v0, a0) to (p1, 0, 0) in duration_s (standard quintic boundary problem)."""
    T = duration_s
    h = p1 - p0
    c3 = (20 * h - 12 * v0 * T - 3 * a0 * T**2) / (2 * T**3)
    c4 = (-30 * h + 16 * v0 * T + 3 * a0 * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * v0 * T - a0 * T**2) / (2 * T**5)
    coef = jnp.stack([p0, v0, 0.5 * a0, c3, c4, c5])
    return Plan(coef=coef, duration_s=jnp.asarray(duration_s, jnp.float32), elapsed_s=jnp.zeros((), jnp.float32))


def hold(p: jnp.ndarray, duration_s: float) -> Plan:
    """A plan that rests at p."""
    z = jnp.zeros_like(p)
    plan = quintic(p, z, z, p, duration_s)
    return plan.replace(elapsed_s=jnp.asarray(duration_s, jnp.float32))


def position(plan: Plan, s: jnp.ndarray) -> jnp.ndarray:
    """Commanded task-space position at plan time s (held after the duration)."""
    s = jnp.where(s < plan.duration_s, s, plan.duration_s)  # not clip: its derivative is 1/2 at the ends
    out = plan.coef[5]
    for k in range(4, -1, -1):  # Horner; s**0 would have a NaN derivative at s = 0
        out = out * s + plan.coef[k]
    return out


def second_order(f, s: jnp.ndarray):
    """(f(s), f'(s), f''(s)) of a function of time, from one nested `jax.jvp`: the outer jvp's
    primal outputs are the inner one's (f, f'), its tangent of f' is f'' (a separate first-order
    jvp would trace f and f' a second time for the same numbers)."""
    one = jnp.ones_like(s)
    (value, first), (_, second) = jax.jvp(lambda t: jax.jvp(f, (t,), (one,)), (s,), (one,))
    return value, first, second


def task_state(plan: Plan, s: jnp.ndarray):
    """(position, velocity, acceleration) of the plan at time s."""
    return second_order(lambda t: position(plan, t), s)


def joint_command(plan: Plan, s: jnp.ndarray, arm: ArmConfig):
    """(q_d, qd_d, qdd_d): IK of the spline and its first two time derivatives at plan time s."""
    return second_order(lambda t: arm_lib.inverse_kinematics(position(plan, t), arm), s)


def replan(plan: Plan, target: jnp.ndarray, duration_s: jnp.ndarray, arm: ArmConfig) -> Plan:
    """New plan from the commanded state of `plan` now to `target` at rest.

    The target is first clipped into the IK workspace, so the forward primitive (1.50 m, 7 cm
    beyond reach) ends at rest on the workspace boundary instead of running into the clip.
    """
    p, v, a = task_state(plan, plan.elapsed_s)
    return quintic(p, v, a, arm_lib.clip_to_workspace(target, arm), duration_s)


def targets(prim: PrimitiveConfig):
    """(targets (2, 2) m, durations (2,) s) indexed by action."""
    return (
        jnp.asarray([prim.home_xy_m, prim.forward_xy_m], jnp.float32),
        jnp.asarray([prim.home_duration_s, prim.forward_duration_s], jnp.float32),
    )
