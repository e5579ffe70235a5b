"""How hard is each paper condition under each geometry? The timing oracle per condition.

For every launch speed of a condition (a grid over its speed range) and every open-loop timing
"wait k control steps at home, then forward" (k = 0..49), one episode from the condition's
start decides whether that timing succeeds (Eq. 2). Per condition and geometry it prints:

- always forward: the share of speeds that k = 0 (the local optimum of an agent that does not
  time) hits;
- best fixed wait: the share that the best single k hits (a timing blind to the observation);
- oracle: the share that some k hits (the ceiling of any wait-then-forward policy);
- waits: the range of the earliest successful k over the speeds that some k hits (how much the
  policy must read the speed to time its stroke);
- strike and correct: the share that some "forward k1 steps, home k2 steps, then forward"
  (k1 in STRIKES, k2 in RETURNS) or some wait hits: the paper's "early commitment ... followed
  by precisely timed corrective maneuvers"; and the share the best single such pair hits.

    python experiments/calibration/difficulty.py [GEOMETRY ...]

Geometries: `reference` (the defaults), `frictionless` (`env.table.puck_damping_Nspm=0`),
`reach_1.40` (`env.arm.ik_max_radius_m=1.40`), `start_y_Y` for Y in 0.30, 0.35, 0.40, -0.35,
-0.25 (the moving pucks start at that y instead of their condition's: beside the condition's
own start, the ends of a window along the launch direction), `frictionless_reach_1.40`,
`stroke_0.55`, `stroke_0.85` and `stroke_1.00` (both primitives last that many seconds instead
of the default). The window condition is taken at its centre start. Physics: `planar` as XLA
ops (the CPU's fastest form of the same step).
"""

import dataclasses
import sys

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import EnvConfig
from airhockey_jax.running.experiment import build_run_config, compose
from airhockey_jax.task.env import AirHockeyEnv, play

WAITS = np.arange(50)
STRIKES = np.arange(1, 16, 2)  # k1: control steps of the first forward stroke
RETURNS = np.arange(2, 42, 2)  # k2: control steps back toward home before the second stroke
SPEED_STEP_MPS = 0.1


def geometry(name: str):
    """(EnvConfig, start y of the moving pucks in m) of a named geometry."""
    env = EnvConfig(mjx_impl="planar", planar_kernel="xla")
    table = lambda **kw: dataclasses.replace(env, table=dataclasses.replace(env.table, **kw))
    arm = lambda e, **kw: dataclasses.replace(e, arm=dataclasses.replace(e.arm, **kw))
    stroke = lambda t: dataclasses.replace(env, primitives=dataclasses.replace(
        env.primitives, home_duration_s=t, forward_duration_s=t))
    return {
        "reference": (env, None),
        "frictionless": (table(puck_damping_Nspm=0.0), None),
        "reach_1.40": (arm(env, ik_max_radius_m=1.40), None),
        "start_y_0.30": (env, 0.30),
        "start_y_0.35": (env, 0.35),
        "start_y_0.40": (env, 0.40),
        "frictionless_reach_1.40": (arm(table(puck_damping_Nspm=0.0), ik_max_radius_m=1.40), None),
        "stroke_0.55": (stroke(0.55), None),
        "stroke_0.85": (stroke(0.85), None),
        "stroke_1.00": (stroke(1.00), None),
        "start_y_-0.35": (env, -0.35),
        "start_y_-0.25": (env, -0.25),
    }[name]


def speed_grid(c, step_mps: float = SPEED_STEP_MPS) -> np.ndarray:
    """Launch speeds (m/s) of condition `c` on a `step_mps` grid over its range; [0] for a
    stationary puck."""
    if c.speed_max_mps == 0:
        return np.zeros(1)
    return np.round(np.arange(c.speed_min_mps, c.speed_max_mps + 1e-9, step_mps), 6)


def starts(c, speeds, y_m: float | None = None) -> np.ndarray:
    """(len(speeds), 4) starts (x, y, vx, vy) of condition `c` in the robot frame (m, m/s): its
    centre start (or start y `y_m`) at each launch speed along its heading."""
    h = np.deg2rad(c.heading_deg)
    y = c.y_m if y_m is None else y_m
    return np.array([(c.x_m, y, v * np.cos(h), v * np.sin(h)) for v in speeds])


def open_loop_hits(env: AirHockeyEnv, starts: np.ndarray, strikes, returns) -> np.ndarray:
    """(starts, policies) bool: does policy i, "forward strikes[i] control steps, home returns[i],
    then forward", succeed (Eq. 2) from each start (x, y, vx, vy) in the robot frame (m, m/s)?
    strikes[i] = 0 is "wait returns[i] steps at home, then forward"."""

    def one(s, a, b):
        _, state = env.reset_to(s[:2], s[2:])
        traj = play(env, state, lambda obs, t: ((t < a) | (t >= a + b)).astype(jnp.int32))
        return traj["success"].any()

    run = jax.jit(jax.vmap(jax.vmap(one, (None, 0, 0)), (0, None, None)))
    return np.asarray(run(jnp.asarray(starts, jnp.float32), jnp.asarray(strikes), jnp.asarray(returns)))


def oracle(env: AirHockeyEnv, starts: np.ndarray) -> np.ndarray:
    """(starts, WAITS) bool: does "wait k control steps at home, then forward" succeed (Eq. 2)
    from each start (x, y, vx, vy) in the robot frame (m, m/s)?"""
    return open_loop_hits(env, starts, np.zeros_like(WAITS), WAITS)


def corrections(env: AirHockeyEnv, starts: np.ndarray) -> np.ndarray:
    """(starts, STRIKES x RETURNS) bool: does "forward k1 steps, home k2 steps, then forward"
    succeed (Eq. 2) from each start (x, y, vx, vy) in the robot frame (m, m/s)?"""
    k1, k2 = (a.ravel() for a in np.meshgrid(STRIKES, RETURNS, indexing="ij"))
    return open_loop_hits(env, starts, k1, k2)


def table_for(name: str, conditions) -> list:
    env_cfg, start_y = geometry(name)
    env = AirHockeyEnv(env_cfg)
    grid = {}  # (x, y, vx, vy) of each distinct start -> its row; the conditions share their speeds
    picks = []
    for c in conditions:
        y = c.y_m if (start_y is None or c.speed_max_mps == 0) else start_y
        keys = [tuple(np.round(row, 6)) for row in starts(c, speed_grid(c), y)]
        picks.append((c.name, [grid.setdefault(k, len(grid)) for k in keys]))
    ok = oracle(env, np.array(list(grid)))
    fix = corrections(env, np.array(list(grid)))
    out = []
    for cname, rows in picks:
        o, f = ok[rows], fix[rows]
        hit = o.any(1)
        first = np.argmax(o, 1)[hit]
        waits = f"{first.min()}-{first.max()}" if hit.any() else "none"
        out.append((cname, o[:, 0].mean(), o.mean(0).max(), hit.mean(), waits, (hit | f.any(1)).mean(), f.mean(0).max()))
    return out


def main(names):
    conditions = build_run_config(compose(["+experiment=paper"])[0]).conditions
    print("| geometry | condition | always forward | best fixed wait | oracle | earliest wait (steps) "
          "| strike and correct, oracle | best fixed strike and correct |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for cname, fwd, fixed, oracle, waits, fix, fix_best in table_for(name, conditions):
            print(f"| {name} | {cname} | {100 * fwd:.0f} % | {100 * fixed:.0f} % | {100 * oracle:.0f} % | {waits} "
                  f"| {100 * fix:.0f} % | {100 * fix_best:.0f} % |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["reference", "frictionless", "stroke_0.55", "stroke_0.85", "start_y_-0.35", "start_y_-0.25"])
