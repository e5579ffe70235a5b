"""Collision (MJX's `collision_primitive`): sphere-capsule (puck-rim) and sphere-sphere
(puck-mallet) distance, point and frame, for the nearest two rims and the mallet."""

from __future__ import annotations

import jax.numpy as jnp

from airhockey_jax.physics.planar.model import PlanarModel
from airhockey_jax.tree import tree_where


def _normalize_with_norm(x, y):
    n = jnp.sqrt(x * x + y * y)
    inv = n + 1e-6 * (n == 0.0)
    return (x / inv, y / inv), n


def _sphere_sphere(p1, r1, p2, r2):
    """MJX's `_sphere_sphere` in the plane: (dist, point, normal from sphere 1 to sphere 2)."""
    (nx, ny), dist = _normalize_with_norm(p2[0] - p1[0], p2[1] - p1[1])
    zero = dist == 0.0
    nx, ny = jnp.where(zero, 1.0, nx), jnp.where(zero, 0.0, ny)
    dist = dist - (r1 + r2)
    pos = (p1[0] + nx * (r1 + dist * 0.5), p1[1] + ny * (r1 + dist * 0.5))
    return dist, pos, (nx, ny)


def contacts(pm: PlanarModel, puck, mallet):
    """(pair, dist, point, normal) of the contacts to constrain, the normal pointing from the
    puck to the other geom: puck-rim (MJX's sphere-capsule) and puck-mallet (sphere-sphere).

    With `PlanarModel.nearest_rims` only the nearest two rims are kept (pair = the first rim's,
    all rim pairs being alike). That is exact: the puck cannot touch three rims at once (the
    goal mouth is wider than the puck), and a contact that does not touch has zero rows, which
    carry no force and no cost."""
    rims = []
    for (a, b), rad in zip(pm.rim_segments, pm.rim_radius):
        abx, aby = b[0] - a[0], b[1] - a[1]
        t = ((puck[0] - a[0]) * abx + (puck[1] - a[1]) * aby) / (abx * abx + aby * aby + 1e-6)
        t = jnp.clip(t, 0.0, 1.0)
        rims.append(_sphere_sphere(puck, pm.puck_radius, (a[0] + t * abx, a[1] + t * aby), rad))
    if pm.nearest_rims:
        pick = tree_where
        first, second = pick(rims[1][0] < rims[0][0], rims[1], rims[0]), pick(rims[1][0] < rims[0][0], rims[0], rims[1])
        for r in rims[2:]:
            closer, between = r[0] < first[0], r[0] < second[0]
            second = pick(closer, first, pick(between, r, second))
            first = pick(closer, r, first)
        rims = [(0,) + first, (0,) + second]
    else:
        rims = [(p,) + r for p, r in enumerate(rims)]
    return rims + [(6,) + _sphere_sphere(puck, pm.puck_radius, mallet, pm.mallet_radius)]
