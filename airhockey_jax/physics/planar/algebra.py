"""List-matrix algebra with structural zeros: a Python `0.0` (`ZERO`) drops out of products and
sums when traced, so the arm and puck blocks of M and the rims' arm entries cost nothing."""

from __future__ import annotations

import jax.numpy as jnp

ZERO = 0.0  # a structural zero: `mul` and `total` drop it when tracing


def is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


def mul(a, b):
    return ZERO if is_zero(a) or is_zero(b) else a * b


def total(xs):
    out = ZERO
    for x in xs:
        if not is_zero(x):
            out = x if is_zero(out) else out + x
    return out


def dot(a, b):
    return total(mul(x, y) for x, y in zip(a, b))


def matvec(m, v):
    return [dot(row, v) for row in m]


def cholesky(a):
    """Lower factor L of a symmetric positive-definite list-matrix (L L' = a), unrolled."""
    n = len(a)
    low = [[ZERO] * n for _ in range(n)]
    for j in range(n):
        d = a[j][j] - total(mul(low[j][k], low[j][k]) for k in range(j))
        low[j][j] = jnp.sqrt(d)
        for i in range(j + 1, n):
            s = total([a[i][j]] + neg([mul(low[i][k], low[j][k]) for k in range(j)]))
            low[i][j] = ZERO if is_zero(s) else s / low[j][j]
    return low


def cho_solve(low, b):
    """x with L L' x = b."""
    n = len(b)
    y = [ZERO] * n
    for i in range(n):
        s = total([b[i]] + neg([mul(low[i][k], y[k]) for k in range(i)]))
        y[i] = ZERO if is_zero(s) else s / low[i][i]
    x = [ZERO] * n
    for i in reversed(range(n)):
        s = total([y[i]] + neg([mul(low[k][i], x[k]) for k in range(i + 1, n)]))
        x[i] = ZERO if is_zero(s) else s / low[i][i]
    return x


def neg(v):
    return [ZERO if is_zero(x) else -x for x in v]


def axpy(a, x, y):
    """a * x + y for list-vectors (a a scalar)."""
    return [total([mul(a, xi), yi]) for xi, yi in zip(x, y)]
