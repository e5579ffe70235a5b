"""Smooth dynamics of the planar chain (MJX's `smooth.py`): kinematics, the arm's mass matrix
M(q) = sum_b m_b (r_b - a_i).(r_b - a_j) + I_b,zz, its RNE bias forces, the 6-dof M."""

from __future__ import annotations

import jax.numpy as jnp

from airhockey_jax.physics.planar.algebra import ZERO, is_zero, neg, total
from airhockey_jax.physics.planar.model import PlanarModel


def arm_frames(pm: PlanarModel, q):
    """Joint anchors (3 xy), centres of mass of link_1..3 (3 xy) and the mallet centre (xy)."""
    anchors, rots = [], []
    o, th = pm.base_xy, ZERO
    for k in range(3):
        if k:
            c, s = rots[-1]
            px, py = pm.body_pos[k]
            o = (o[0] + c * px - s * py, o[1] + s * px + c * py)
        th = q[k] if is_zero(th) else th + q[k]
        anchors.append(o)
        rots.append((jnp.cos(th), jnp.sin(th)))
    c, s = rots[2]
    mx, my = pm.mallet_xy
    mallet = (anchors[2][0] + c * mx - s * my, anchors[2][1] + s * mx + c * my)
    return anchors, _centres_of_mass(pm, anchors, rots), mallet


def _centres_of_mass(pm: PlanarModel, anchors, rots):
    """World xy of link_1..3's centres of mass from their frames (`arm_frames`)."""
    coms = []
    for k in range(3):
        c, s = rots[k]
        cx, cy = pm.body_com[k]
        coms.append((anchors[k][0] + c * cx - s * cy, anchors[k][1] + s * cx + c * cy))
    return coms


def arm_mass_matrix(pm: PlanarModel, anchors, coms):
    """The arm's (3, 3) block of M(q) (kg m^2) as a list-matrix: sum over distal bodies b of
    m_b (r_b - a_i).(r_b - a_j) + I_b,zz (anchors a and centres of mass r from `arm_frames`)."""
    mass = [[ZERO] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(i, 3):
            terms = []
            for b in range(j, 3):
                ri = (coms[b][0] - anchors[i][0], coms[b][1] - anchors[i][1])
                rj = (coms[b][0] - anchors[j][0], coms[b][1] - anchors[j][1])
                terms.append(pm.body_mass[b] * (ri[0] * rj[0] + ri[1] * rj[1]) + pm.body_izz[b])
            mass[i][j] = mass[j][i] = total(terms)
    return mass


def _zx(r):
    """z x r for a planar vector r."""
    return (neg([r[1]])[0], r[0])


def arm_bias(pm: PlanarModel, qd, anchors, coms):
    """Coriolis and centrifugal forces of the arm (3 N m), MJX's RNE with qdd = 0 for the planar
    chain: c_i = sum over bodies k >= i of m_k (z x (r_k - a_i)) . acc_k, with acc_k the
    acceleration of body k's centre of mass r_k at zero joint acceleration,
    acc(p) = sum_{i <= k} qd_i z x (v(p) - v(a_i)). Angular accelerations are zero, and the
    gyroscopic torques w x I w are normal to the hinges, so they add nothing. Anchors a and
    centres of mass r from `arm_frames`."""

    def vel(p, k):  # velocity of point p fixed to body k
        terms = [tuple(qd[i] * z for z in _zx((p[0] - anchors[i][0], p[1] - anchors[i][1]))) for i in range(k + 1)]
        return (total(t[0] for t in terms), total(t[1] for t in terms))

    v_anchor = [(ZERO, ZERO)] + [vel(anchors[i], i - 1) for i in range(1, 3)]
    acc = []
    for k in range(3):
        v = vel(coms[k], k)
        terms = [tuple(qd[i] * z for z in _zx((v[0] - v_anchor[i][0], v[1] - v_anchor[i][1]))) for i in range(k + 1)]
        acc.append((total(t[0] for t in terms), total(t[1] for t in terms)))
    bias = []
    for i in range(3):
        terms = []
        for k in range(i, 3):
            jx, jy = _zx((coms[k][0] - anchors[i][0], coms[k][1] - anchors[i][1]))
            terms.append(pm.body_mass[k] * (jx * acc[k][0] + jy * acc[k][1]))
        bias.append(total(terms))
    return bias


def mass_matrix(pm: PlanarModel, arm_mass):
    """The (6, 6) M as a list-matrix: the arm block and the puck's constant diagonal."""
    mass = [[ZERO] * 6 for _ in range(6)]
    for i in range(3):
        for j in range(3):
            mass[i][j] = arm_mass[i][j]
    mass[3][3] = mass[4][4] = pm.puck_mass
    mass[5][5] = pm.puck_izz
    return mass
