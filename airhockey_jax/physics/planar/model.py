"""`PlanarModel`: the constants of the compiled `MjModel` that the step reads, checked against
the planar table of `physics/table.py`."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

ARM_BODIES = ("link_1", "link_2", "link_3")
RIMS = ("rim_left", "rim_right", "rim_home_l", "rim_home_r", "rim_away_l", "rim_away_r")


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
    # the warm start's contexts, the line search's cost points and its bracketing updates (the
    # last with the step it takes) each from one XLA kernel
    # (`one_kernel`; `EnvConfig.planar_kernel=xla_grouped`): for XLA's CPU compiler, not in Pallas kernels
    grouped: bool = False

    @classmethod
    def from_mj_model(cls, m: mujoco.MjModel, ls_iterations: int | None = None, grouped: bool = False) -> "PlanarModel":
        """Reads `m` (`table.make_model`); `ls_iterations` replaces the line-search cap as
        `table.put_mjx_model` does for MJX; `grouped` sets `PlanarModel.grouped`."""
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
        return cls(**pair, **rest, nearest_rims=rims_alike, grouped=grouped)
