"""Constraint rows (MJX's `constraint.py`): joint limits and contacts, elliptic or pyramidal
cone; impedance d(r) from solimp, k = 1 / (d_max^2 tc^2 zeta^2), b = 2 / (d_max tc) from solref,
R = (1 - d) / d * invweight, aref = -b J qd - k d r."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from airhockey_jax.physics.planar.algebra import ZERO, axpy, dot, mul, neg, total
from airhockey_jax.physics.planar.collision import contacts
from airhockey_jax.physics.planar.model import PlanarModel


def _kbi(pm: PlanarModel, solref, solimp, pos):
    """MJX's `constraint._kbi`: stiffness, damping and impedance of a row at violation `pos`."""
    timeconst, dampratio = solref
    if pm.refsafe:
        timeconst = max(timeconst, 2 * pm.timestep)
    dmin, dmax, width, mid, power = solimp
    dmin = min(max(dmin, mujoco.mjMINIMP), mujoco.mjMAXIMP)
    dmax = min(max(dmax, mujoco.mjMINIMP), mujoco.mjMAXIMP)
    width = max(mujoco.mjMINVAL, width)
    mid = min(max(mid, mujoco.mjMINIMP), mujoco.mjMAXIMP)
    power = max(1.0, power)
    k = 1.0 / (dmax * dmax * timeconst * timeconst * dampratio * dampratio)
    b = 2.0 / (dmax * timeconst)
    x = jnp.abs(pos) / width
    pw = (lambda v: v ** int(power)) if float(power).is_integer() else (lambda v: jnp.power(v, power))
    imp_a = (1.0 / mid ** (power - 1)) * pw(x)
    imp_b = 1 - (1.0 / (1 - mid) ** (power - 1)) * pw(1 - x)
    imp = dmin + jnp.where(x < mid, imp_a, imp_b) * (dmax - dmin)
    imp = jnp.where(x > 1.0, dmax, jnp.clip(imp, dmin, dmax))
    return k, b, imp


@dataclasses.dataclass
class _Row:
    """One quadratic constraint row (limit, frictionless or pyramidal contact): cost
    0.5 D (J qacc - aref)^2 where J qacc - aref < 0."""

    J: list
    D: object
    aref: object


@dataclasses.dataclass
class _Cone:
    """One elliptic contact (normal row n, tangent row t) with cone mu and friction f."""

    n: _Row
    t: _Row
    mu: float
    f: float
    dm: object


def _row(pm, J, qvel, invweight, solref, solimp, pos, pos_aref):
    k, b, imp = _kbi(pm, solref, solimp, pos)
    r = jnp.maximum(invweight * (1 - imp) / imp, mujoco.mjMINVAL)
    aref = -b * dot(J, qvel)
    if pos_aref is not None:
        aref = aref - k * imp * pos_aref
    return _Row(J=J, D=1.0 / r, aref=aref)


def constraint_rows(pm: PlanarModel, qpos, qvel, anchors, mallet):
    """MJX's `make_constraint` for this model: joint limits, then the 7 contacts.

    Returns (rows, cones): quadratic rows, and the elliptic contacts (empty for pyramidal).
    """
    rows, cones = [], []
    for i in range(3):  # slide/hinge limits
        lo, hi = pm.jnt_range[i]
        dmin, dmax = qpos[i] - lo, hi - qpos[i]
        pos = jnp.minimum(dmin, dmax)
        active = pos < 0
        sign = jnp.where(dmin < dmax, 1.0, -1.0) * active
        J = [ZERO] * 6
        J[i] = sign
        rows.append(_row(pm, J, qvel, pm.dof_invweight[i], pm.jnt_solref[i], pm.jnt_solimp[i], pos, pos * active))
    puck = (qpos[3], qpos[4])
    for p, dist, cpos, (nx, ny) in contacts(pm, puck, mallet):
        active = dist < 0
        # translation Jacobian (x, y) of the contact point on the puck: slides, then yaw about
        # the puck centre; on the mallet (link_3): hinges about the arm's anchors
        rx, ry = cpos[0] - puck[0], cpos[1] - puck[1]
        puck_cols = [(ZERO, ZERO)] * 3 + [(1.0, ZERO), (ZERO, 1.0), (-ry, rx)]
        if p < 6:  # rim (world body) minus puck: J = frame (0 - jac_puck)
            cols = [(neg([cx])[0], neg([cy])[0]) for cx, cy in puck_cols]
        else:  # mallet minus puck
            arm_cols = [(-(cpos[1] - a[1]), cpos[0] - a[0]) for a in anchors]
            cols = [(ax, ay) for ax, ay in arm_cols] + [(neg([cx])[0], neg([cy])[0]) for cx, cy in puck_cols[3:]]
        Jn = [mul(active, total([mul(nx, cx), mul(ny, cy)])) for cx, cy in cols]
        Jt = [mul(active, total([mul(-ny, cx), mul(nx, cy)])) for cx, cy in cols]
        iw, fr = pm.pair_invweight[p], pm.pair_friction[p]
        sr, si = pm.pair_solref[p], pm.pair_solimp[p]
        if pm.elliptic:
            n = _row(pm, Jn, qvel, iw, sr, si, dist, dist * active)
            t = _row(pm, Jt, qvel, iw / pm.impratio, sr, si, dist, None)
            mu = fr / np.sqrt(pm.impratio)
            cones.append(_Cone(n=n, t=t, mu=mu, f=fr, dm=n.D / max(mu * mu * (1 + mu * mu), mujoco.mjMINVAL)))
        elif pm.pair_condim[p] == 1:
            rows.append(_row(pm, Jn, qvel, iw, sr, si, dist, dist * active))
        else:  # pyramid edges n +- f t1, n +- f t2 (t2 is vertical: its rows are J_n)
            iw_edge = (iw + fr * fr * iw) * 2 * fr * fr / pm.impratio
            for edge in (axpy(fr, Jt, Jn), axpy(-fr, Jt, Jn), Jn, Jn):
                rows.append(_row(pm, edge, qvel, iw_edge, sr, si, dist, dist * active))
    return rows, cones
