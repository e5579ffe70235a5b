"""The table's physics step written for this model: MJX's JAX pipeline, specialised.

`step(model, qpos, qvel, qacc_warmstart, ctrl)` computes what `mjx.step` computes for the
MJCF of `table.py`, with the same equations, solver and arithmetic (float32, or float64 with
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

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from airhockey_jax.physics.lanes import lanes_kernel

ZERO = 0.0  # a structural zero: `_mul` and `_sum` drop it when tracing

ARM_BODIES = ("link_1", "link_2", "link_3")
RIMS = ("rim_left", "rim_right", "rim_home_l", "rim_home_r", "rim_away_l", "rim_away_r")


def _is_zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


def _mul(a, b):
    return ZERO if _is_zero(a) or _is_zero(b) else a * b


def _sum(xs):
    out = ZERO
    for x in xs:
        if not _is_zero(x):
            out = x if _is_zero(out) else out + x
    return out


def _dot(a, b):
    return _sum(_mul(x, y) for x, y in zip(a, b))


def _matvec(m, v):
    return [_dot(row, v) for row in m]


def _cholesky(a):
    """Lower factor L of a symmetric positive-definite list-matrix (L L' = a), unrolled."""
    n = len(a)
    low = [[ZERO] * n for _ in range(n)]
    for j in range(n):
        d = a[j][j] - _sum(_mul(low[j][k], low[j][k]) for k in range(j))
        low[j][j] = jnp.sqrt(d)
        for i in range(j + 1, n):
            s = _sum([a[i][j]] + _neg([_mul(low[i][k], low[j][k]) for k in range(j)]))
            low[i][j] = ZERO if _is_zero(s) else s / low[j][j]
    return low


def _cho_solve(low, b):
    """x with L L' x = b."""
    n = len(b)
    y = [ZERO] * n
    for i in range(n):
        s = _sum([b[i]] + _neg([_mul(low[i][k], y[k]) for k in range(i)]))
        y[i] = ZERO if _is_zero(s) else s / low[i][i]
    x = [ZERO] * n
    for i in reversed(range(n)):
        s = _sum([y[i]] + _neg([_mul(low[k][i], x[k]) for k in range(i + 1, n)]))
        x[i] = ZERO if _is_zero(s) else s / low[i][i]
    return x


def _neg(v):
    return [ZERO if _is_zero(x) else -x for x in v]


def _axpy(a, x, y):
    """a * x + y for list-vectors (a a scalar)."""
    return [_sum([_mul(a, xi), yi]) for xi, yi in zip(x, y)]


# ----------------------------------------------------------------------------- the model
@dataclasses.dataclass(frozen=True)
class PlanarModel:
    """The constants of the compiled `MjModel` that `step` reads (floats, metres, kg, s).

    Built by `from_mj_model`, which checks that the model is the planar table of `table.py`.
    """

    base_xy: tuple  # world position of joint_1's anchor
    body_pos: tuple  # (3,) xy of link_k's frame in its parent's frame (link_1: (0, 0) from the base)
    body_mass: tuple  # (3,) kg, link_1..3 (link_3 carries the fused hand and end effector)
    body_com: tuple  # (3,) xy of the centre of mass in the body frame
    body_izz: tuple  # (3,) kg m^2, inertia about the vertical through the centre of mass
    mallet_xy: tuple  # mallet centre in link_3's frame
    puck_mass: float
    puck_izz: float
    damping: tuple  # (6,) N s/m or N m s/rad per dof
    ctrl_range: tuple  # (3,) (lo, hi) N m
    jnt_range: tuple  # (3,) (lo, hi) rad
    jnt_solref: tuple  # (3,) (timeconst s, dampratio)
    jnt_solimp: tuple  # (3,) (dmin, dmax, width m, midpoint, power)
    dof_invweight: tuple  # (3,) the limits' invweight0
    rim_segments: tuple  # (6,) ((x0, y0), (x1, y1)): world ends of each rim capsule's segment
    rim_radius: tuple  # (6,)
    puck_radius: float
    mallet_radius: float
    pair_friction: tuple  # (7,) tangential friction (rims, then mallet)
    pair_condim: tuple  # (7,)
    pair_solref: tuple
    pair_solimp: tuple
    pair_invweight: tuple  # (7,) body_invweight0 of the two bodies, translation, summed
    timestep: float
    impratio: float
    tolerance: float
    ls_tolerance: float
    iterations: int
    ls_iterations: int
    elliptic: bool
    warmstart: bool
    refsafe: bool
    nearest_rims: bool  # the 6 rim pairs are alike: constrain only the nearest two (`contacts`)

    @classmethod
    def from_mj_model(cls, m: mujoco.MjModel, ls_iterations: int | None = None) -> "PlanarModel":
        """Reads `m` (`table.make_model`); `ls_iterations` replaces the line-search cap as
        `table.put_mjx_model` does for MJX."""
        f = lambda x: tuple(float(v) for v in np.ravel(x))
        body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
        geom = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
        arm = [body(n) for n in ARM_BODIES]
        puck_body = m.geom_bodyid[geom("puck")]
        mallet = geom("mallet")
        assert m.nv == 6 and m.nq == 6 and m.nu == 3, "the planar step needs the model of table.py"
        assert list(m.body_parentid[arm]) == [0, arm[0], arm[1]] and m.geom_bodyid[mallet] == arm[2]
        assert np.allclose(m.body_quat[arm], [1, 0, 0, 0]) and np.allclose(m.body_pos[arm[1:], 1:], 0)
        assert np.allclose(m.jnt_pos, 0) and np.allclose(m.jnt_axis[[0, 1, 2, 5]], [0, 0, 1])
        assert np.allclose(m.dof_armature, 0) and np.allclose(m.jnt_stiffness, 0)
        assert np.allclose(m.body_ipos[puck_body], 0) and np.allclose(m.geom_pos[geom("puck"), :2], 0)
        assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
        assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP or not m.dof_damping.any()
        izz = []
        for b in arm + [puck_body]:  # vertical inertia of the principal-axes inertia (body z is world z)
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, m.body_iquat[b])
            izz.append(float(rot.reshape(3, 3)[2] ** 2 @ m.body_inertia[b]))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        segs, radii = [], []
        for n in RIMS:
            g = geom(n)
            axis, half = d.geom_xmat[g].reshape(3, 3)[:, 2], m.geom_size[g, 1]
            assert abs(axis[2]) < 1e-9 and abs(d.geom_xpos[g, 2] - d.geom_xpos[geom("puck"), 2]) < 1e-9
            segs.append((f(d.geom_xpos[g, :2] - half * axis[:2]), f(d.geom_xpos[g, :2] + half * axis[:2])))
            radii.append(float(m.geom_size[g, 0]))
        pair_geoms = [(geom(n), geom("puck")) for n in RIMS] + [(mallet, geom("puck"))]
        assert m.npair == 7 and [tuple(p) for p in zip(m.pair_geom1, m.pair_geom2)] == pair_geoms
        assert np.allclose(m.pair_friction[:, 0], m.pair_friction[:, 1]), "isotropic tangential friction"
        assert not m.pair_margin.any() and not m.pair_gap.any() and not m.pair_solreffriction.any()
        assert (m.pair_solref > 0).all() and (m.jnt_solref[:3] > 0).all()
        elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        assert set(m.pair_dim) <= ({3} if elliptic else {1, 3})
        inv = m.body_invweight0[:, 0]
        pair = dict(  # per contact pair: rims, then the mallet
            pair_friction=f(m.pair_friction[:, 0]),
            pair_condim=tuple(int(c) for c in m.pair_dim),
            pair_solref=tuple(f(r) for r in m.pair_solref),
            pair_solimp=tuple(f(r) for r in m.pair_solimp),
            pair_invweight=tuple(float(inv[m.geom_bodyid[g1]] + inv[m.geom_bodyid[g2]]) for g1, g2 in pair_geoms),
        )
        rest = dict(
            base_xy=f(m.body_pos[arm[0], :2]),
            body_pos=((0.0, 0.0),) + tuple(f(m.body_pos[b, :2]) for b in arm[1:]),
            body_mass=f(m.body_mass[arm]),
            body_com=tuple(f(m.body_ipos[b, :2]) for b in arm),
            body_izz=tuple(izz[:3]),
            mallet_xy=f(m.geom_pos[mallet, :2]),
            puck_mass=float(m.body_mass[puck_body]),
            puck_izz=izz[3],
            damping=f(m.dof_damping),
            ctrl_range=tuple(f(r) for r in m.actuator_ctrlrange),
            jnt_range=tuple(f(r) for r in m.jnt_range[:3]),
            jnt_solref=tuple(f(r) for r in m.jnt_solref[:3]),
            jnt_solimp=tuple(f(r) for r in m.jnt_solimp[:3]),
            dof_invweight=f(m.dof_invweight0[:3]),
            rim_segments=tuple(segs),
            rim_radius=tuple(radii),
            puck_radius=float(m.geom_size[geom("puck"), 0]),
            mallet_radius=float(m.geom_size[mallet, 0]),
            timestep=float(m.opt.timestep),
            impratio=float(m.opt.impratio),
            tolerance=float(m.opt.tolerance),
            ls_tolerance=float(m.opt.ls_tolerance),
            iterations=int(m.opt.iterations),
            ls_iterations=int(m.opt.ls_iterations if ls_iterations is None else ls_iterations),
            elliptic=bool(elliptic),
            warmstart=not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART,
            refsafe=not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE,
        )
        rims_alike = all(len(set(v[:6])) == 1 for v in pair.values())
        return cls(**pair, **rest, nearest_rims=rims_alike)


# ------------------------------------------------------------------------ smooth dynamics
def arm_frames(pm: PlanarModel, q):
    """Joint anchors (3 xy), centres of mass of link_1..3 (3 xy) and the mallet centre (xy)."""
    anchors, rots = [], []
    o, th = pm.base_xy, ZERO
    for k in range(3):
        if k:
            c, s = rots[-1]
            px, py = pm.body_pos[k]
            o = (o[0] + c * px - s * py, o[1] + s * px + c * py)
        th = q[k] if _is_zero(th) else th + q[k]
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
            mass[i][j] = mass[j][i] = _sum(terms)
    return mass


def _zx(r):
    """z x r for a planar vector r."""
    return (_neg([r[1]])[0], r[0])


def arm_bias(pm: PlanarModel, qd, anchors, coms):
    """Coriolis and centrifugal forces of the arm (3 N m), MJX's RNE with qdd = 0 for the planar
    chain: c_i = sum over bodies k >= i of m_k (z x (r_k - a_i)) . acc_k, with acc_k the
    acceleration of body k's centre of mass r_k at zero joint acceleration,
    acc(p) = sum_{i <= k} qd_i z x (v(p) - v(a_i)). Angular accelerations are zero, and the
    gyroscopic torques w x I w are normal to the hinges, so they add nothing. Anchors a and
    centres of mass r from `arm_frames`."""

    def vel(p, k):  # velocity of point p fixed to body k
        terms = [tuple(qd[i] * z for z in _zx((p[0] - anchors[i][0], p[1] - anchors[i][1]))) for i in range(k + 1)]
        return (_sum(t[0] for t in terms), _sum(t[1] for t in terms))

    v_anchor = [(ZERO, ZERO)] + [vel(anchors[i], i - 1) for i in range(1, 3)]
    acc = []
    for k in range(3):
        v = vel(coms[k], k)
        terms = [tuple(qd[i] * z for z in _zx((v[0] - v_anchor[i][0], v[1] - v_anchor[i][1]))) for i in range(k + 1)]
        acc.append((_sum(t[0] for t in terms), _sum(t[1] for t in terms)))
    bias = []
    for i in range(3):
        terms = []
        for k in range(i, 3):
            jx, jy = _zx((coms[k][0] - anchors[i][0], coms[k][1] - anchors[i][1]))
            terms.append(pm.body_mass[k] * (jx * acc[k][0] + jy * acc[k][1]))
        bias.append(_sum(terms))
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


# ------------------------------------------------------------------------------ collision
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
        pick = lambda c, x, y: jax.tree.map(lambda u, v: jnp.where(c, u, v), x, y)
        first, second = pick(rims[1][0] < rims[0][0], rims[1], rims[0]), pick(rims[1][0] < rims[0][0], rims[0], rims[1])
        for r in rims[2:]:
            closer, between = r[0] < first[0], r[0] < second[0]
            second = pick(closer, first, pick(between, r, second))
            first = pick(closer, r, first)
        rims = [(0,) + first, (0,) + second]
    else:
        rims = [(p,) + r for p, r in enumerate(rims)]
    return rims + [(6,) + _sphere_sphere(puck, pm.puck_radius, mallet, pm.mallet_radius)]


# ---------------------------------------------------------------------------- constraints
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
    aref = -b * _dot(J, qvel)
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
            cols = [(_neg([cx])[0], _neg([cy])[0]) for cx, cy in puck_cols]
        else:  # mallet minus puck
            arm_cols = [(-(cpos[1] - a[1]), cpos[0] - a[0]) for a in anchors]
            cols = [(ax, ay) for ax, ay in arm_cols] + [(_neg([cx])[0], _neg([cy])[0]) for cx, cy in puck_cols[3:]]
        Jn = [_mul(active, _sum([_mul(nx, cx), _mul(ny, cy)])) for cx, cy in cols]
        Jt = [_mul(active, _sum([_mul(-ny, cx), _mul(nx, cy)])) for cx, cy in cols]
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
            for edge in (_axpy(fr, Jt, Jn), _axpy(-fr, Jt, Jn), Jn, Jn):
                rows.append(_row(pm, edge, qvel, iw_edge, sr, si, dist, dist * active))
    return rows, cones


# --------------------------------------------------------------------------------- solver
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
            if not _is_zero(j):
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
                if not _is_zero(j):
                    force_terms[i].append(j * fr)
        # cone Hessian (Newton), rows/cols (n, t) of MJX's 6x6 h with u2 = 0
        tt = jnp.maximum(t, mujoco.mjMINVAL)
        ttt = jnp.maximum(tt * tt * tt, mujoco.mjMINVAL)
        scale = c.dm * middle
        h00 = scale * c.mu * c.mu
        h01 = scale * (-c.mu / tt * u1) * c.mu * c.f
        h11 = scale * (c.mu * u0 / ttt * u1 * u1 + c.mu * c.mu - c.mu * u0 / tt) * c.f * c.f
        cone_out.append((u0, u1, middle, bottom, (h00, h01, h11)))
    qfrc_constraint = [_sum(ts) for ts in force_terms]
    gauss = 0.5 * _dot([_sum([a, _neg([s])[0]]) for a, s in zip(ctx.Ma, qfrc_smooth)],
                       [_sum([a, _neg([s])[0]]) for a, s in zip(ctx.qacc, qacc_smooth)])
    cost = _sum(cost_terms)
    return dataclasses.replace(ctx, active=active, cone=cone_out, qfrc_constraint=qfrc_constraint,
                               cost=cost + gauss, prev_cost=ctx.cost, gauss=gauss)


def _update_gradient(pm, rows, cones, mass, qfrc_smooth, ctx: _Ctx) -> _Ctx:
    """MJX's `solver._update_gradient` (Newton): grad = M qacc - qfrc_smooth - qfrc_constraint,
    Mgrad = H^-1 grad with H = M + J' (D active + cone Hessians) J."""
    grad = [_sum([a, _neg([s])[0], _neg([f])[0]]) for a, s, f in zip(ctx.Ma, qfrc_smooth, ctx.qfrc_constraint)]
    h = [[[mass[i][j]] for j in range(6)] for i in range(6)]  # upper triangle (j >= i), mirrored
    for row, act in zip(rows, ctx.active):
        w = row.D * act
        for i in range(6):
            for j in range(i, 6):
                if not (_is_zero(row.J[i]) or _is_zero(row.J[j])):
                    h[i][j].append(row.J[i] * row.J[j] * w)
    for c, (u0, u1, middle, bottom, (h00, h01, h11)) in zip(cones, ctx.cone):
        wn, wt = c.n.D * bottom + h00, c.t.D * bottom + h11
        for i in range(6):
            for j in range(i, 6):
                ni, nj, ti, tj = c.n.J[i], c.n.J[j], c.t.J[i], c.t.J[j]
                cross = _sum([_mul(ni, tj), _mul(ti, nj)])
                h[i][j].extend([_mul(_mul(ni, nj), wn), _mul(_mul(ti, tj), wt), _mul(cross, h01)])
    sym = [[_sum(h[min(i, j)][max(i, j)]) for j in range(6)] for i in range(6)]
    return dataclasses.replace(ctx, grad=grad, Mgrad=_cho_solve(_cholesky(sym), grad))


def _context(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, qacc) -> _Ctx:
    """MJX's `Context.create` (without the gradient) at `qacc`."""
    jaref = [_sum([_dot(r.J, qacc), -r.aref]) for r in rows]
    cjaref = [(_sum([_dot(c.n.J, qacc), -c.n.aref]), _sum([_dot(c.t.J, qacc), -c.t.aref])) for c in cones]
    ctx = _Ctx(qacc=qacc, Ma=_matvec(mass, qacc), jaref=jaref, cjaref=cjaref, active=None, cone=None,
               qfrc_constraint=None, cost=jnp.inf, prev_cost=0.0)
    return _update_constraint(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, ctx)


def _linesearch(pm, rows, cones, mass, qfrc_smooth, ctx: _Ctx, search, trace) -> _Ctx:
    """MJX's `solver._linesearch`: a bracketing Newton search on the cost along `search`
    (`trace`: of M, floored at mjMINVAL)."""
    smag = jnp.sqrt(_sum(_mul(s, s) for s in search)) * trace
    gtol = pm.tolerance * pm.ls_tolerance * smag
    dtype = jnp.asarray(smag).dtype
    mv = _matvec(mass, search)
    jv = [_dot(r.J, search) for r in rows]
    cjv = [(_dot(c.n.J, search), _dot(c.t.J, search)) for c in cones]
    quad_gauss = (ctx.gauss, _sum([_dot(search, ctx.Ma), -_dot(search, qfrc_smooth)]), 0.5 * _dot(search, mv))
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
            tot = [_sum([tot[0], q0 * act]), _sum([tot[1], q1 * act]), _sum([tot[2], q2 * act])]
        for c, (q0, q1, q2), (u0, uu, v0, uv, vv) in zip(cones, cquad, cuv):
            n = u0 + alpha * v0
            tsqr = uu + alpha * (2 * uv + alpha * vv)
            t = jnp.sqrt(tsqr)
            bottom = ((tsqr <= 0) & (n < 0)) | ((tsqr > 0) & ((c.mu * n + t) <= 0))
            middle = (tsqr > 0) & (n < (c.mu * t)) & ((c.mu * n + t) > 0)
            tot = [_sum([tot[0], q0 * bottom]), _sum([tot[1], q1 * bottom]), _sum([tot[2], q2 * bottom])]
            t = t + (t == 0) * mujoco.mjMINVAL
            tsqr = tsqr + (tsqr == 0) * mujoco.mjMINVAL
            t1 = (uv + alpha * vv) / t
            t2 = vv / t - (uv + alpha * vv) * t1 / tsqr
            dm = c.dm * middle
            nmt = n - c.mu * t
            cost = _sum([cost, 0.5 * dm * nmt * nmt])
            d0 = _sum([d0, dm * nmt * (v0 - c.mu * t1)])
            d1 = _sum([d1, dm * ((v0 - c.mu * t1) ** 2 - nmt * c.mu * t2)])
        q0, q1, q2 = (jnp.asarray(x, dtype) for x in tot)
        cost = cost + alpha * alpha * q2 + alpha * q1 + q0
        d0 = d0 + 2 * alpha * q2 + q1
        d1 = d1 + 2 * q2 + (q2 == 0) * mujoco.mjMINVAL
        return (alpha, cost, d0, d1)

    where = lambda c, a, b: tuple(jnp.where(c, x, y) for x, y in zip(a, b))
    newton = lambda p: p[0] - p[2] / p[3]  # the minimum of the point's quadratic model
    # the cost points run in loops with one `point` each in the code (less code to compile for
    # the kernels and the CPU; the same points and values as five written-out evaluations)
    like = jnp.zeros_like(smag)  # a per-lane zero (a block of lanes in a kernel)
    # p0 at step length 0, then lo at its Newton point
    p0, lo = _points_looped(point, 2, lambda k, ps: jnp.where(k == 0, 0.0, newton(ps[0])).astype(dtype), like)
    rows_0 = jnp.maximum(p0[1] - quad_gauss[0], 0.0)
    rows_2 = jnp.maximum(0.5 * p0[3] - quad_gauss[2], 0.0)
    dmag = 2.0 * jnp.sqrt(rows_0 * rows_2) + jnp.abs(quad_gauss[1])
    gtol_accept = jnp.maximum(gtol, 8 * jnp.finfo(dmag.dtype).eps * dmag)
    lesser = lo[2] < p0[2]
    hi, lo = where(lesser, p0, lo), where(lesser, lo, p0)
    swap = jnp.ones((), bool)
    in_bracket = lambda x, y: ((x < y) & (y < 0)) | ((x > y) & (y > 0))
    for _ in range(pm.ls_iterations):
        run = swap & ~((jnp.abs(lo[2]) < gtol_accept) & (lo[1] < p0[1])) & ~((jnp.abs(hi[2]) < gtol_accept) & (hi[1] < p0[1]))
        alphas = (newton(lo), newton(hi), 0.5 * (lo[0] + hi[0]))
        pick = lambda k, _: jnp.where(k == 0, alphas[0], jnp.where(k == 1, alphas[1], alphas[2]))
        lo_next, hi_next, mid = _points_looped(point, 3, pick, like)
        s1 = in_bracket(lo[2], lo_next[2])
        nlo = where(s1, lo_next, lo)
        s2 = in_bracket(nlo[2], mid[2])
        nlo = where(s2, mid, nlo)
        s3 = in_bracket(nlo[2], hi_next[2])
        nlo = where(s3, hi_next, nlo)
        s4 = in_bracket(hi[2], hi_next[2]) | ((hi[2] < 0) & (hi_next[2] > 0))
        nhi = where(s4, hi_next, hi)
        s5 = in_bracket(nhi[2], mid[2])
        nhi = where(s5, mid, nhi)
        s6 = in_bracket(nhi[2], lo_next[2])
        nhi = where(s6, lo_next, nhi)
        nswap = s1 | s2 | s3 | s4 | s5 | s6
        cand = (lo_next, hi_next, mid)
        conv = [(jnp.abs(c[2]) < gtol_accept) & (c[1] < p0[1]) for c in cand]
        costs = [jnp.where(cv, c[1], jnp.inf) for cv, c in zip(conv, cand)]
        # argmin, first index on ties
        best = where((costs[1] < costs[0]) & (costs[1] <= costs[2]), cand[1], cand[0])
        best = where((costs[2] < costs[0]) & (costs[2] < costs[1]), cand[2], best)
        done = conv[0] | conv[1] | conv[2]
        nlo, nhi = where(done, best, nlo), where(done, best, nhi)
        nswap = nswap & ~done
        lo, hi, swap = where(run, nlo, lo), where(run, nhi, hi), jnp.where(run, nswap, swap)
    improved = (lo[1] < p0[1]) | (hi[1] < p0[1])
    alpha = jnp.where(lo[1] < hi[1], lo[0], hi[0]) * improved
    qacc = _axpy(alpha, search, ctx.qacc)
    ma = _axpy(alpha, mv, ctx.Ma)
    jaref = [j + alpha * v for j, v in zip(ctx.jaref, jv)]
    cjaref = [(jn + alpha * vn, jt + alpha * vt) for (jn, jt), (vn, vt) in zip(ctx.cjaref, cjv)]
    return dataclasses.replace(ctx, qacc=qacc, Ma=ma, jaref=jaref, cjaref=cjaref)


def _as_lanes(p, like):
    """The values of `p` as per-lane arrays shaped and typed like `like` (a loop's carry)."""
    return tuple(jnp.broadcast_to(jnp.asarray(v, like.dtype), like.shape) for v in p)


def _points_looped(point, n, alpha_of, like):
    """Points p_0 .. p_{n-1}, p_k = point(alpha_of(k, ps)), as a `fori_loop` around one
    `point`; `alpha_of` may read the points p_i, i < k, already in `ps`."""
    def body(k, ps):
        p = _as_lanes(point(alpha_of(k, ps)), like)
        return tuple(tuple(jnp.where(k == i, a, b) for a, b in zip(p, ps[i])) for i in range(n))

    return jax.lax.fori_loop(0, n, body, ((like,) * 4,) * n)


def _select(cond, new: _Ctx, old: _Ctx) -> _Ctx:
    """`new` where `cond`, else `old`, field by field."""
    pick = lambda a, b: jax.tree.map(lambda x, y: jnp.where(cond, x, y), a, b)
    return _Ctx(**{f.name: pick(getattr(new, f.name), getattr(old, f.name)) for f in dataclasses.fields(_Ctx)})


_CARRIED = ("qacc", "Ma", "jaref", "cjaref", "active", "cone", "qfrc_constraint", "cost", "gauss")


def _warm_context(args, qacc_smooth, qacc_warmstart) -> _Ctx:
    """MJX's warm start: the context at qacc_smooth, or at qacc_warmstart where that costs
    less (ties: qacc_smooth), as a two-pass `fori_loop` around one `_context` (less code)."""
    like = jnp.zeros_like(qacc_smooth[0])  # a per-lane zero (a block of lanes in a kernel)

    def context(k):
        qacc = [jnp.where(k == 0, s, w) for s, w in zip(qacc_smooth, qacc_warmstart)]
        ctx = _context(*args, qacc)
        as_lanes = lambda v: jnp.broadcast_to(v, like.shape)
        return {f: jax.tree.map(as_lanes, getattr(ctx, f)) for f in _CARRIED}

    def body(k, best):
        new = context(k)
        take = (k == 0) | (new["cost"] < best["cost"])
        return jax.tree.map(lambda a, b: jnp.where(take, a, b), new, best)

    init = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(context, 0))
    return _Ctx(**jax.lax.fori_loop(0, 2, body, init), prev_cost=jnp.inf)


def solve(pm: PlanarModel, rows, cones, mass, qfrc_smooth, qacc_smooth, qacc_warmstart):
    """MJX's `solver.solve` (Newton): qacc, from the warm start or qacc_smooth, whichever costs
    less, then `iterations` Newton steps with MJX's stopping rule."""
    args = (pm, rows, cones, mass, qfrc_smooth, qacc_smooth)
    if pm.warmstart:  # MJX then re-creates the context at the chosen qacc: the same numbers
        ctx = _warm_context(args, qacc_smooth, qacc_warmstart)
    else:
        ctx = _context(*args, qacc_smooth)
    ctx = _update_gradient(pm, rows, cones, mass, qfrc_smooth, ctx)
    search = _neg(ctx.Mgrad)
    trace = jnp.maximum(mujoco.mjMINVAL, _sum([mass[i][i] for i in range(6)]))
    for it in range(pm.iterations):
        new = _linesearch(pm, rows, cones, mass, qfrc_smooth, ctx, search, trace)
        if it + 1 < pm.iterations:  # after the last step only qacc is used
            new = _update_constraint(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, new)
            new = _update_gradient(pm, rows, cones, mass, qfrc_smooth, new)
        if pm.iterations > 1:  # MJX's while loop: stop on small improvement or gradient
            improvement = (ctx.prev_cost - ctx.cost) / trace
            gradient = jnp.sqrt(_sum(_mul(g, g) for g in ctx.grad)) / trace
            run = (improvement >= pm.tolerance) & (gradient >= pm.tolerance)
            new = _select(run, new, ctx)
        ctx = new
        search = _neg(ctx.Mgrad) if ctx.Mgrad is not None else search
    return ctx.qacc


def forward(pm: PlanarModel, qpos, qvel, qacc_warmstart, ctrl):
    """MJX's `forward` for this model: (qacc, arm M(q) block, arm bias forces), list-vectors."""
    q, qd = [qpos[i] for i in range(6)], [qvel[i] for i in range(6)]
    anchors, coms, mallet = arm_frames(pm, q[:3])
    arm_mass = arm_mass_matrix(pm, anchors, coms)
    bias = arm_bias(pm, qd[:3], anchors, coms)
    mass = mass_matrix(pm, arm_mass)
    act = [jnp.clip(ctrl[i], lo, hi) for i, (lo, hi) in enumerate(pm.ctrl_range)] + [ZERO] * 3
    passive = [ZERO if b == 0.0 else -b * v for b, v in zip(pm.damping, qd)]
    bias6 = bias + [ZERO] * 3
    qfrc_smooth = [_sum([p, _neg([b])[0], a]) for p, b, a in zip(passive, bias6, act)]
    qacc_smooth = _cho_solve(_cholesky(mass), qfrc_smooth)
    rows, cones = constraint_rows(pm, q, qd, anchors, mallet)
    qacc = solve(pm, rows, cones, mass, qfrc_smooth, qacc_smooth, [qacc_warmstart[i] for i in range(6)])
    return qacc, arm_mass, bias


def step_fields(pm: PlanarModel, qpos, qvel, qacc_warmstart, ctrl):
    """`step` on list-vectors of per-lane values (scalars, or vectors of lanes in the kernel)."""
    qacc, arm_mass, bias = forward(pm, qpos, qvel, qacc_warmstart, ctrl)
    qvel = [v + a * pm.timestep for v, a in zip(qvel, qacc)]
    qpos = [p + v * pm.timestep for p, v in zip(qpos, qvel)]
    return qpos, qvel, qacc, arm_mass, bias


def step(pm: PlanarModel, qpos, qvel, qacc_warmstart, ctrl):
    """One physics step of one lane (MJX's `step`: `forward`, then semi-implicit Euler).

    Returns (qpos', qvel', qacc, arm M(q) (3, 3), arm bias (3,)) as arrays; M and the bias
    are those of the forward pass at the step's start, as `mjx.step` leaves them in its Data.
    """
    qpos_l, qvel_l, qacc, arm_mass, bias = step_fields(pm, [qpos[i] for i in range(6)], [qvel[i] for i in range(6)],
                                                        [qacc_warmstart[i] for i in range(6)], [ctrl[i] for i in range(3)])
    f = lambda x: jnp.asarray(x, qpos.dtype)
    vec = lambda xs: jnp.stack([f(x) for x in xs])
    return vec(qpos_l), vec(qvel_l), vec(qacc), jnp.stack([vec(row) for row in arm_mass]), vec(bias)


# ------------------------------------------------------------------- the step as kernel rows
STEP_IN, STEP_OUT = 21, 30  # qpos, qvel, qacc_warmstart (6 each), ctrl (3) -> qpos, qvel, qacc, M (9), bias (3)


def pack_step_out(qpos, qvel, qacc, arm_mass, bias) -> list:
    """`step`'s outputs as the `STEP_OUT` rows of a kernel: qpos, qvel, qacc (6 each), the arm's
    M row-major (9), its bias (3)."""
    return qpos + qvel + qacc + [v for row in arm_mass for v in row] + bias


def unpack_step_out(y):
    """(qpos, qvel, qacc, M, bias) from the first `STEP_OUT` rows `y` packed by `pack_step_out`:
    an array (M then (3, 3)) or a list of rows (M then 3 lists of 3)."""
    m = y[18:27]
    mass = m.reshape(3, 3) if hasattr(m, "reshape") else [m[0:3], m[3:6], m[6:9]]
    return y[0:6], y[6:12], y[12:18], mass, y[27:30]


def step_rows(pm: PlanarModel, x_ref):
    """`step` on the rows of a kernel block (`STEP_IN` in, `STEP_OUT` out)."""
    x = [x_ref[i, :] for i in range(STEP_IN)]
    return pack_step_out(*step_fields(pm, x[0:6], x[6:12], x[12:18], x[18:21]))


@functools.lru_cache(maxsize=16)
def kernel_step(pm: PlanarModel, interpret: bool = False):
    """`step` for one lane whose `vmap` is one Pallas kernel over all lanes (`lanes_kernel`)."""
    one = lanes_kernel(functools.partial(step_rows, pm), STEP_IN, STEP_OUT, interpret)

    def run(qpos, qvel, qacc_warmstart, ctrl):
        return unpack_step_out(one(jnp.concatenate([qpos, qvel, qacc_warmstart, ctrl])))

    return run
