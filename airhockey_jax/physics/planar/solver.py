"""MJX's Newton solver (`solver.py`) for this model: warm start, the Newton step on the primal
cost 0.5 (qacc - qacc_smooth)' M (qacc - qacc_smooth) + s(J qacc - aref), MJX's line search
and stopping rule (cost points and the warm start's two contexts as short loops around one
copy of their code)."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco

from airhockey_jax.one_kernel import one_kernel
from airhockey_jax.physics.planar.algebra import ZERO, axpy, cho_solve, cholesky, dot, is_zero, matvec, mul, neg, total
from airhockey_jax.physics.planar.model import PlanarModel
from airhockey_jax.tree import tree_where


@dataclasses.dataclass
class _Ctx:
    """MJX's solver `Context` for this model (list-vectors of per-lane values)."""

    qacc: list
    Ma: list
    jaref: list  # per quadratic row
    cjaref: list  # per cone: (n, t)
    active: list
    cone: list  # per cone: (u0, u1, middle zone, bottom zone, cone Hessian entries (h00, h01, h11))
    qfrc_constraint: list
    cost: object
    prev_cost: object
    gauss: object = ZERO
    grad: list = None
    Mgrad: list = None


def _update_constraint(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, ctx: _Ctx) -> _Ctx:
    """MJX's `solver._update_constraint`: forces, active set, cone Hessian and cost."""
    force_terms = [[] for _ in range(6)]
    cost_terms, active = [], []
    for row, jar in zip(rows, ctx.jaref):
        act = jar < 0
        active.append(act)
        f = row.D * -jar * act
        cost_terms.append(0.5 * row.D * jar * jar * act)
        for i, j in enumerate(row.J):
            if not is_zero(j):
                force_terms[i].append(j * f)
    cone_out = []
    for c, (jn, jt) in zip(cones, ctx.cjaref):
        u0, u1 = jn * c.mu, jt * c.f
        t = jnp.sqrt(u1 * u1)
        bottom = ((t <= 0) & (u0 < 0)) | ((t > 0) & ((c.mu * u0 + t) <= 0))
        middle = (t > 0) & (u0 < c.mu * t) & ((c.mu * u0 + t) > 0)
        fn = c.n.D * -jn * bottom
        ft = c.t.D * -jt * bottom
        cost_terms.append(0.5 * (c.n.D * jn * jn + c.t.D * jt * jt) * bottom)
        nmt = u0 - c.mu * t
        cost_terms.append(0.5 * c.dm * nmt * nmt * middle)
        force = -c.dm * nmt * c.mu * middle
        fn = fn + force
        ft = ft + (-force / (t + ~middle * mujoco.mjMINVAL)) * u1 * c.f
        for i in range(6):
            for j, fr in ((c.n.J[i], fn), (c.t.J[i], ft)):
                if not is_zero(j):
                    force_terms[i].append(j * fr)
        # cone Hessian (Newton), rows/cols (n, t) of MJX's 6x6 h with u2 = 0
        tt = jnp.maximum(t, mujoco.mjMINVAL)
        ttt = jnp.maximum(tt * tt * tt, mujoco.mjMINVAL)
        scale = c.dm * middle
        h00 = scale * c.mu * c.mu
        h01 = scale * (-c.mu / tt * u1) * c.mu * c.f
        h11 = scale * (c.mu * u0 / ttt * u1 * u1 + c.mu * c.mu - c.mu * u0 / tt) * c.f * c.f
        cone_out.append((u0, u1, middle, bottom, (h00, h01, h11)))
    qfrc_constraint = [total(ts) for ts in force_terms]
    gauss = 0.5 * dot([total([a, neg([s])[0]]) for a, s in zip(ctx.Ma, qfrc_smooth)],
                       [total([a, neg([s])[0]]) for a, s in zip(ctx.qacc, qacc_smooth)])
    cost = total(cost_terms)
    return dataclasses.replace(ctx, active=active, cone=cone_out, qfrc_constraint=qfrc_constraint,
                               cost=cost + gauss, prev_cost=ctx.cost, gauss=gauss)


def _update_gradient(pm, rows, cones, mass, qfrc_smooth, ctx: _Ctx) -> _Ctx:
    """MJX's `solver._update_gradient` (Newton): grad = M qacc - qfrc_smooth - qfrc_constraint,
    Mgrad = H^-1 grad with H = M + J' (D active + cone Hessians) J."""
    grad = [total([a, neg([s])[0], neg([f])[0]]) for a, s, f in zip(ctx.Ma, qfrc_smooth, ctx.qfrc_constraint)]
    h = [[[mass[i][j]] for j in range(6)] for i in range(6)]  # upper triangle (j >= i), mirrored
    for row, act in zip(rows, ctx.active):
        w = row.D * act
        for i in range(6):
            for j in range(i, 6):
                if not (is_zero(row.J[i]) or is_zero(row.J[j])):
                    h[i][j].append(row.J[i] * row.J[j] * w)
    for c, (u0, u1, middle, bottom, (h00, h01, h11)) in zip(cones, ctx.cone):
        wn, wt = c.n.D * bottom + h00, c.t.D * bottom + h11
        for i in range(6):
            for j in range(i, 6):
                ni, nj, ti, tj = c.n.J[i], c.n.J[j], c.t.J[i], c.t.J[j]
                cross = total([mul(ni, tj), mul(ti, nj)])
                h[i][j].extend([mul(mul(ni, nj), wn), mul(mul(ti, tj), wt), mul(cross, h01)])
    sym = [[total(h[min(i, j)][max(i, j)]) for j in range(6)] for i in range(6)]
    return dataclasses.replace(ctx, grad=grad, Mgrad=cho_solve(cholesky(sym), grad))


def _context(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, qacc) -> _Ctx:
    """MJX's `Context.create` (without the gradient) at `qacc`."""
    jaref = [total([dot(r.J, qacc), -r.aref]) for r in rows]
    cjaref = [(total([dot(c.n.J, qacc), -c.n.aref]), total([dot(c.t.J, qacc), -c.t.aref])) for c in cones]
    ctx = _Ctx(qacc=qacc, Ma=matvec(mass, qacc), jaref=jaref, cjaref=cjaref, active=None, cone=None,
               qfrc_constraint=None, cost=jnp.inf, prev_cost=0.0)
    return _update_constraint(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, ctx)


def _linesearch(pm, rows, cones, mass, qfrc_smooth, ctx: _Ctx, search, trace) -> _Ctx:
    """MJX's `solver._linesearch`: a bracketing Newton search on the cost along `search`
    (`trace`: of M, floored at mjMINVAL)."""
    smag = jnp.sqrt(total(mul(s, s) for s in search)) * trace
    gtol = pm.tolerance * pm.ls_tolerance * smag
    dtype = jnp.asarray(smag).dtype
    mv = matvec(mass, search)
    jv = [dot(r.J, search) for r in rows]
    cjv = [(dot(c.n.J, search), dot(c.t.J, search)) for c in cones]
    quad_gauss = (ctx.gauss, total([dot(search, ctx.Ma), -dot(search, qfrc_smooth)]), 0.5 * dot(search, mv))
    quad = [(0.5 * r.D * j * j, r.D * v * j, 0.5 * r.D * v * v) for r, j, v in zip(rows, ctx.jaref, jv)]
    cquad, cuv = [], []
    for c, (jn, jt), (vn, vt), (u0, u1, *_rest) in zip(cones, ctx.cjaref, cjv, ctx.cone):
        cquad.append((0.5 * (c.n.D * jn * jn + c.t.D * jt * jt), c.n.D * vn * jn + c.t.D * vt * jt,
                      0.5 * (c.n.D * vn * vn + c.t.D * vt * vt)))
        v0, v1 = vn * c.mu, vt * c.f
        cuv.append((u0, u1 * u1, v0, u1 * v1, v1 * v1))

    def point(alpha):
        tot = list(quad_gauss)
        cost = d0 = d1 = ZERO
        for (q0, q1, q2), j, v in zip(quad, ctx.jaref, jv):
            act = (j + alpha * v) < 0
            tot = [total([tot[0], q0 * act]), total([tot[1], q1 * act]), total([tot[2], q2 * act])]
        for c, (q0, q1, q2), (u0, uu, v0, uv, vv) in zip(cones, cquad, cuv):
            n = u0 + alpha * v0
            tsqr = uu + alpha * (2 * uv + alpha * vv)
            t = jnp.sqrt(tsqr)
            bottom = ((tsqr <= 0) & (n < 0)) | ((tsqr > 0) & ((c.mu * n + t) <= 0))
            middle = (tsqr > 0) & (n < (c.mu * t)) & ((c.mu * n + t) > 0)
            tot = [total([tot[0], q0 * bottom]), total([tot[1], q1 * bottom]), total([tot[2], q2 * bottom])]
            t = t + (t == 0) * mujoco.mjMINVAL
            tsqr = tsqr + (tsqr == 0) * mujoco.mjMINVAL
            t1 = (uv + alpha * vv) / t
            t2 = vv / t - (uv + alpha * vv) * t1 / tsqr
            dm = c.dm * middle
            nmt = n - c.mu * t
            cost = total([cost, 0.5 * dm * nmt * nmt])
            d0 = total([d0, dm * nmt * (v0 - c.mu * t1)])
            d1 = total([d1, dm * ((v0 - c.mu * t1) ** 2 - nmt * c.mu * t2)])
        q0, q1, q2 = (jnp.asarray(x, dtype) for x in tot)
        cost = cost + alpha * alpha * q2 + alpha * q1 + q0
        d0 = d0 + 2 * alpha * q2 + q1
        d1 = d1 + 2 * q2 + (q2 == 0) * mujoco.mjMINVAL
        return _Point(alpha=alpha, cost=cost, d0=d0, d1=d1)

    where = lambda c, a, b: _Point(*(jnp.where(c, x, y) for x, y in zip(a, b)))
    newton = lambda p: p.alpha - p.d0 / p.d1  # the minimum of the point's quadratic model
    # the cost points run in loops with one `point` each in the code (less code to compile for
    # the kernels and the CPU; the same points and values as five written-out evaluations)
    like = lane_zero(smag)
    # p0 at step length 0, then lo at its Newton point
    p0, lo = _points_looped(point, 2, lambda k, ps: jnp.where(k == 0, 0.0, newton(ps[0])).astype(dtype), like,
                              pm.grouped)
    rows_0 = jnp.maximum(p0.cost - quad_gauss[0], 0.0)
    rows_2 = jnp.maximum(0.5 * p0.d1 - quad_gauss[2], 0.0)
    dmag = 2.0 * jnp.sqrt(rows_0 * rows_2) + jnp.abs(quad_gauss[1])
    gtol_accept = jnp.maximum(gtol, 8 * jnp.finfo(dmag.dtype).eps * dmag)
    lesser = lo.d0 < p0.d0
    hi, lo = where(lesser, p0, lo), where(lesser, lo, p0)
    swap = jnp.ones((), bool)
    in_bracket = lambda x, y: ((x < y) & (y < 0)) | ((x > y) & (y > 0))
    converged = lambda p: (jnp.abs(p.d0) < gtol_accept) & (p.cost < p0.cost)

    def bracket(lo, hi, swap, lo_next, hi_next, mid):
        """One bracketing update from the iteration's three new points."""
        run = swap & ~converged(lo) & ~converged(hi)
        s1 = in_bracket(lo.d0, lo_next.d0)
        nlo = where(s1, lo_next, lo)
        s2 = in_bracket(nlo.d0, mid.d0)
        nlo = where(s2, mid, nlo)
        s3 = in_bracket(nlo.d0, hi_next.d0)
        nlo = where(s3, hi_next, nlo)
        s4 = in_bracket(hi.d0, hi_next.d0) | ((hi.d0 < 0) & (hi_next.d0 > 0))
        nhi = where(s4, hi_next, hi)
        s5 = in_bracket(nhi.d0, mid.d0)
        nhi = where(s5, mid, nhi)
        s6 = in_bracket(nhi.d0, lo_next.d0)
        nhi = where(s6, lo_next, nhi)
        nswap = s1 | s2 | s3 | s4 | s5 | s6
        cand = (lo_next, hi_next, mid)
        conv = [converged(c) for c in cand]
        costs = [jnp.where(cv, c.cost, jnp.inf) for cv, c in zip(conv, cand)]
        # argmin, first index on ties
        best = where((costs[1] < costs[0]) & (costs[1] <= costs[2]), cand[1], cand[0])
        best = where((costs[2] < costs[0]) & (costs[2] < costs[1]), cand[2], best)
        done = conv[0] | conv[1] | conv[2]
        nlo, nhi = where(done, best, nlo), where(done, best, nhi)
        nswap = nswap & ~done
        return where(run, nlo, lo), where(run, nhi, hi), jnp.where(run, nswap, swap)

    def finish(lo, hi):
        """The step length of the better end (0 without improvement) and the context there."""
        improved = (lo.cost < p0.cost) | (hi.cost < p0.cost)
        alpha = jnp.where(lo.cost < hi.cost, lo.alpha, hi.alpha) * improved
        qacc = axpy(alpha, search, ctx.qacc)
        ma = axpy(alpha, mv, ctx.Ma)
        jaref = [j + alpha * v for j, v in zip(ctx.jaref, jv)]
        cjaref = [(jn + alpha * vn, jt + alpha * vt) for (jn, jt), (vn, vt) in zip(ctx.cjaref, cjv)]
        return qacc, ma, jaref, cjaref

    # grouped: each bracketing update, the last one with the final step, one XLA kernel (its
    # outputs' shared chain of selections computed once, not again in each output's kernel)
    group = one_kernel if pm.grouped else (lambda fn: fn)
    for it in range(pm.ls_iterations):
        alphas = (newton(lo), newton(hi), 0.5 * (lo.alpha + hi.alpha))
        pick = lambda k, _: jnp.where(k == 0, alphas[0], jnp.where(k == 1, alphas[1], alphas[2]))
        points = _points_looped(point, 3, pick, like, pm.grouped)
        if it + 1 < pm.ls_iterations:
            lo, hi, swap = group(bracket)(lo, hi, swap, *points)
        else:
            qacc, ma, jaref, cjaref = group(lambda *a: finish(*bracket(*a)[:2]))(lo, hi, swap, *points)
    return dataclasses.replace(ctx, qacc=qacc, Ma=ma, jaref=jaref, cjaref=cjaref)


def lane_zero(x):
    """A zero shaped, typed and batched as the per-lane value `x` (a block of lanes in a kernel):
    a loop carry that starts from it is batched under `vmap` as the loop's output is, so the
    loop's body is batched once instead of a second time once its carry turns out batched (a
    zero of `zeros_like` is the same for every lane). The loops below never read their initial
    carry."""
    return jnp.where(True, jnp.zeros((), x.dtype), x)


def _as_lanes(p: "_Point", like) -> "_Point":
    """The values of `p` as per-lane arrays shaped and typed like `like` (a loop's carry)."""
    return _Point(*(jnp.broadcast_to(jnp.asarray(v, like.dtype), like.shape) for v in p))


def _points_looped(point, n, alpha_of, like, grouped: bool = False):
    """Points p_0 .. p_{n-1}, p_k = point(alpha_of(k, ps)), as a `fori_loop` around one
    `point`; `alpha_of` may read the points p_i, i < k, already in `ps`. `grouped`: each point's
    values and the loop's new carry from one XLA kernel (`one_kernel`)."""
    def body(k, ps):
        p = _as_lanes(point(alpha_of(k, ps)), like)
        return tuple(_Point(*(jnp.where(k == i, a, b) for a, b in zip(p, ps[i]))) for i in range(n))

    return jax.lax.fori_loop(0, n, one_kernel(body) if grouped else body, (_Point(like, like, like, like),) * n)


def _select(cond, new: _Ctx, old: _Ctx) -> _Ctx:
    """`new` where `cond`, else `old`, field by field."""
    return _Ctx(**{f.name: tree_where(cond, getattr(new, f.name), getattr(old, f.name)) for f in dataclasses.fields(_Ctx)})


class _Point(NamedTuple):
    """A line-search point: the step length and the cost with its first and second derivative
    along the search direction there."""

    alpha: jnp.ndarray
    cost: jnp.ndarray
    d0: jnp.ndarray  # d cost / d alpha
    d1: jnp.ndarray  # d^2 cost / d alpha^2


class _Warm(NamedTuple):
    """The warm start's loop carry: the `_Ctx` fields of the cheaper context so far."""

    qacc: list
    Ma: list
    jaref: list
    cjaref: list
    active: list
    cone: list
    qfrc_constraint: list
    cost: jnp.ndarray
    gauss: jnp.ndarray


def _warm_context(args, qacc_smooth, qacc_warmstart) -> _Ctx:
    """MJX's warm start: the context at qacc_smooth, or at qacc_warmstart where that costs
    less (ties: qacc_smooth), as a two-pass `fori_loop` around one `_context` (less code);
    with `PlanarModel.grouped` each pass (a context and the choice) one XLA kernel (`one_kernel`)."""
    like = lane_zero(qacc_smooth[0])

    def context(k):
        qacc = [jnp.where(k == 0, s, w) for s, w in zip(qacc_smooth, qacc_warmstart)]
        ctx = _context(*args, qacc)
        as_lanes = lambda v: jnp.broadcast_to(v, like.shape)
        return _Warm(**{f: jax.tree.map(as_lanes, getattr(ctx, f)) for f in _Warm._fields})

    def body(k, best: _Warm) -> _Warm:
        new = context(k)
        return tree_where((k == 0) | (new.cost < best.cost), new, best)

    init = jax.tree.map(lambda a: jnp.broadcast_to(like.astype(a.dtype), a.shape), jax.eval_shape(context, 0))
    return _Ctx(**jax.lax.fori_loop(0, 2, one_kernel(body) if args[0].grouped else body, init)._asdict(), prev_cost=jnp.inf)


def solve(pm: PlanarModel, rows, cones, mass, qfrc_smooth, qacc_smooth, qacc_warmstart):
    """MJX's `solver.solve` (Newton): qacc, from the warm start or qacc_smooth, whichever costs
    less, then `iterations` Newton steps with MJX's stopping rule."""
    args = (pm, rows, cones, mass, qfrc_smooth, qacc_smooth)
    if pm.warmstart:  # MJX then re-creates the context at the chosen qacc: the same numbers
        ctx = _warm_context(args, qacc_smooth, qacc_warmstart)
    else:
        ctx = _context(*args, qacc_smooth)
    ctx = _update_gradient(pm, rows, cones, mass, qfrc_smooth, ctx)
    search = neg(ctx.Mgrad)
    trace = jnp.maximum(mujoco.mjMINVAL, total([mass[i][i] for i in range(6)]))
    for it in range(pm.iterations):
        new = _linesearch(pm, rows, cones, mass, qfrc_smooth, ctx, search, trace)
        if it + 1 < pm.iterations:  # after the last step only qacc is used
            new = _update_constraint(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, new)
            new = _update_gradient(pm, rows, cones, mass, qfrc_smooth, new)
        if pm.iterations > 1:  # MJX's while loop: stop on small improvement or gradient
            improvement = (ctx.prev_cost - ctx.cost) / trace
            gradient = jnp.sqrt(total(mul(g, g) for g in ctx.grad)) / trace
            run = (improvement >= pm.tolerance) & (gradient >= pm.tolerance)
            new = _select(run, new, ctx)
        ctx = new
        search = neg(ctx.Mgrad) if ctx.Mgrad is not None else search
    return ctx.qacc
