"""Typed configuration of the whole system; every constant carries its unit in its name.

The dataclasses here are *static* configuration (hashable, frozen): they fix array shapes and the
compiled program. Quantities that vary between lanes of one program (puck start distributions,
encoder ranges) live in pytrees built from them (`env.TaskParams`, `encoder.EncoderParams`).
Facts cited as "FACTS §n" refer to `shared/reference/FACTS.md`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Tuple

# Robot frame = world frame shifted by +1.51 m in x (FACTS §1).
ROBOT_BASE_WORLD_X_M = -1.51


class ConfigError(ValueError):
    """A configuration value is invalid; raised before anything is compiled."""


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class TableConfig:
    """Table, rims and puck (FACTS §2). Lengths in world frame, metres."""

    half_length_m: float = 0.974  # inner rim faces at world x = +-0.974
    half_width_m: float = 0.519  # inner rim faces at world y = +-0.519
    goal_half_width_m: float = 0.125  # goal mouth |y| < 0.125 in both end rims
    rim_radius_m: float = 0.045  # rims are capsules of half the 0.09 m rim width
    puck_radius_m: float = 0.03165
    puck_height_m: float = 0.01  # centre of the contact geometry above the surface
    puck_mass_kg: float = 0.01
    puck_inertia_kgm2: Tuple[float, float, float] = (2.5e-6, 2.5e-6, 5e-6)
    puck_damping_Nspm: float = 0.005  # slide joints x, y
    puck_yaw_damping_Nmsprad: float = 2e-6
    rim_solref: Tuple[float, float] = (0.0075, 0.1)  # (time constant s, damping ratio)
    rim_solimp: Tuple[float, ...] = (0.99, 0.999, 0.001, 0.5, 2.0)
    rim_friction: float = 10000.0  # tangential; the reference's rim is near no-slip
    rim_condim: int = 3
    mallet_radius_m: float = 0.04815
    mallet_solref: Tuple[float, float] = (0.02, 0.3)
    mallet_solimp: Tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    timestep_s: float = 0.001
    solver_iterations: int = 2
    solver_ls_iterations: int = 4

    def validate(self) -> None:
        _check(self.puck_radius_m > 0 and self.mallet_radius_m > 0, "radii must be positive")
        _check(0 < self.goal_half_width_m < self.half_width_m, "goal mouth must fit the end rim")
        _check(self.timestep_s > 0, "timestep_s must be positive")
        _check(self.rim_condim in (1, 3), "rim_condim must be 1 or 3")


@dataclasses.dataclass(frozen=True)
class ArmConfig:
    """The 3-joint planar arm and its joint controller (FACTS §3)."""

    link_lengths_m: Tuple[float, float, float] = (0.55, 0.44, 0.44)
    link_masses_kg: Tuple[float, float, float] = (3.0, 2.0, 2.0)
    link_com_m: Tuple[float, float, float] = (0.25, 0.2, 0.2)
    link_inertia_kgm2: Tuple[Tuple[float, float, float], ...] = (
        (0.064375, 0.064375, 0.00375),
        (0.0335, 0.0335, 0.003),
        (0.0335, 0.0335, 0.003),
    )
    hand_mass_kg: float = 0.1
    ee_mass_kg: float = 0.1
    joint_range_rad: Tuple[float, float, float] = (2.9670597283903604, 1.8, 2.0943951023931953)
    joint_velocity_limit_radps: Tuple[float, float, float] = (math.pi / 2, math.pi / 2, 2 * math.pi / 3)
    torque_limit_Nm: Tuple[float, float, float] = (100.0, 50.0, 30.0)
    kp_Nmprad: Tuple[float, float, float] = (960.0, 480.0, 240.0)
    kd_Nmsprad: Tuple[float, float, float] = (60.0, 20.0, 4.0)
    velocity_filter_new: float = 0.274  # qd_f <- 0.274 qd + 0.726 qd_f (reference controller)
    # Inverse kinematics: targets are clipped to this annulus around the base (robot frame).
    # Near full stretch (1.43 m) dq/dr diverges; 1.25 m keeps joint 2 within its speed limit.
    ik_min_radius_m: float = 0.30
    ik_max_radius_m: float = 1.25
    initial_joint_pos_rad: Optional[Tuple[float, float, float]] = None  # None: IK of home target

    @property
    def reach_m(self) -> float:
        return float(sum(self.link_lengths_m))

    def validate(self) -> None:
        _check(all(l > 0 for l in self.link_lengths_m), "link lengths must be positive")
        _check(0 < self.ik_min_radius_m < self.ik_max_radius_m < self.reach_m,
               f"need 0 < ik_min_radius_m < ik_max_radius_m < reach {self.reach_m:.3f} m")
        _check(0 < self.velocity_filter_new <= 1, "velocity_filter_new must be in (0, 1]")


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """Two motion primitives (paper Methods): task-space quintic splines to fixed targets.

    The paper gives no durations. 0.85 s for the 0.55 m home->forward stroke (to the clipped
    target at 1.25 m) is about the shortest that keeps the commanded joint speeds of the IK
    below the reference limits (joint 2 binds, near full stretch), and the mallet still passes
    x = 0.92 m (a puck at 1.0 m) at about 1.2 m/s, enough to send the puck past 1.5 m.
    """

    home_xy_m: Tuple[float, float] = (0.70, 0.0)  # action 0, robot frame
    forward_xy_m: Tuple[float, float] = (1.50, 0.0)  # action 1, robot frame (beyond reach)
    home_duration_s: float = 0.85
    forward_duration_s: float = 0.85

    def validate(self) -> None:
        _check(self.home_duration_s > 0 and self.forward_duration_s > 0,
               "primitive durations must be positive")


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Paper Eq. 2."""

    success_x_m: float = 1.5
    success_vx_mps: float = 0.1
    success_reward: float = 20.0
    contact_distance_m: float = 0.08
    contact_gain_per_mps: float = 0.2
    step_penalty: float = -0.1


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    table: TableConfig = TableConfig()
    arm: ArmConfig = ArmConfig()
    primitives: PrimitiveConfig = PrimitiveConfig()
    reward: RewardConfig = RewardConfig()
    n_substeps: int = 20  # 1 kHz physics per 50 Hz control step
    time_limit_s: float = 2.0

    @property
    def control_dt_s(self) -> float:
        return self.n_substeps * self.table.timestep_s

    @property
    def max_steps(self) -> int:
        return int(round(self.time_limit_s / self.control_dt_s))

    def validate(self) -> None:
        self.table.validate()
        self.arm.validate()
        self.primitives.validate()
        _check(self.n_substeps >= 1, "n_substeps must be >= 1")
        _check(self.time_limit_s > 0, f"time_limit_s must be positive, got {self.time_limit_s}")
        _check(self.max_steps >= 1, "time_limit_s is shorter than one control step")


# Playing area in the robot frame (FACTS §1).
def table_bounds_robot(table: TableConfig) -> Tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the playing area in the robot frame, metres."""
    cx = -ROBOT_BASE_WORLD_X_M
    return (cx - table.half_length_m, cx + table.half_length_m, -table.half_width_m, table.half_width_m)
