"""The table's playing area in the robot frame (docs/facts.md §1) and the puck starts it admits.
Plain Python on a `TableConfig`: the run's validation reads it before anything compiles."""

from __future__ import annotations

import math
from typing import Tuple

from airhockey_jax.config import ROBOT_BASE_WORLD_X_M, ConditionConfig, ConfigError, TableConfig, check


# Playing area in the robot frame (docs/facts.md §1).
def table_bounds_robot(table: TableConfig) -> Tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the playing area in the robot frame, metres."""
    cx = -ROBOT_BASE_WORLD_X_M
    return (cx - table.half_length_m, cx + table.half_length_m, -table.half_width_m, table.half_width_m)


def check_puck_start(table: TableConfig, x_m: float, y_m: float, x_window_m: float = 0.0,
                     speed_min_mps: float = 0.0, speed_max_mps: float = 0.0, y_window_m: float = 0.0,
                     speeds_mps: Tuple[float, ...] = ()) -> None:
    """ConfigError unless the start distribution (robot frame) keeps the puck on the table, its
    speed range is ordered and non-negative and a speed set lies inside that range."""
    x_lo, x_hi, y_lo, y_hi = table_bounds_robot(table)
    r = table.puck_radius_m
    check(x_window_m >= 0, f"x_window_m must be >= 0, got {x_window_m}")
    check(y_window_m >= 0, f"y_window_m must be >= 0, got {y_window_m}")
    check(speed_min_mps >= 0 and speed_max_mps >= 0, f"speeds must be >= 0, got [{speed_min_mps}, {speed_max_mps}]")
    check(speed_min_mps <= speed_max_mps, f"speed range has min > max: [{speed_min_mps}, {speed_max_mps}] m/s")
    check(all(isinstance(v, (int, float)) and math.isfinite(v) for v in speeds_mps),
           f"speeds_mps must be finite numbers, got {list(speeds_mps)}")
    check(all(speed_min_mps <= v <= speed_max_mps for v in speeds_mps),
           f"speeds_mps {list(speeds_mps)} must lie in [speed_min_mps, speed_max_mps] = [{speed_min_mps}, "
           f"{speed_max_mps}] m/s (the range the encoder's velocity tuning spans)")
    xa, xb = x_m - x_window_m / 2, x_m + x_window_m / 2
    ya, yb = y_m - y_window_m / 2, y_m + y_window_m / 2
    check(x_lo + r <= xa and xb <= x_hi - r and y_lo + r <= ya and yb <= y_hi - r,
           f"puck start x in [{xa:.3f}, {xb:.3f}], y in [{ya:.3f}, {yb:.3f}] m (robot frame) is outside the table: "
           f"the puck centre must stay in x [{x_lo + r:.3f}, {x_hi - r:.3f}], y [{y_lo + r:.3f}, {y_hi - r:.3f}]")


def check_condition_start(table: TableConfig, c: ConditionConfig) -> None:
    """`check_puck_start` of a declared condition, the ConfigError naming the condition."""
    try:
        check_puck_start(table, c.x_m, c.y_m, c.x_window_m, c.speed_min_mps, c.speed_max_mps, c.y_window_m, c.speeds_mps)
    except ConfigError as e:
        raise ConfigError(f"condition {c.name!r}: {e}") from None
