"""Top view of the table with the puck and mallet paths of scripted episodes.

    python -m airhockey_jax.viz --out experiments/table/topview.png

A scripted policy switches to the forward primitive when the puck is due at the centre line
within `--lead` seconds (the timing the agent must learn); one episode per start condition.
"""

from __future__ import annotations

import argparse
import os

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import EnvConfig, table_bounds_robot
from airhockey_jax.env import AirHockeyEnv, make_task, rollout


def scripted_policy(lead_s: float):
    def policy(obs, t):
        eta = jnp.abs(obs[1]) / jnp.maximum(jnp.abs(obs[3]), 1e-3)
        return (eta <= lead_s).astype(jnp.int32)

    return policy


def draw_table(ax, cfg: EnvConfig):
    import matplotlib.patches as mp

    x0, x1, y0, y1 = table_bounds_robot(cfg.table)
    g = cfg.table.goal_half_width_m
    ax.add_patch(mp.Rectangle((x0, y0), x1 - x0, y1 - y0, fc="#eef4fb", ec="none"))
    for xs, ys in (([x0, x1], [y1, y1]), ([x0, x1], [y0, y0]), ([x0, x0], [g, y1]), ([x0, x0], [-g, y0]),
                   ([x1, x1], [g, y1]), ([x1, x1], [-g, y0])):
        ax.plot(xs, ys, color="0.3", lw=4, solid_capstyle="round")
    ax.axvline(cfg.reward.success_x_m, color="tab:green", ls=":", lw=1)
    ax.text(cfg.reward.success_x_m + 0.01, y0 + 0.02, "success x > 1.5 m", color="tab:green", fontsize=7)
    ax.add_patch(mp.Circle((0.0, 0.0), cfg.arm.ik_max_radius_m, fc="none", ec="0.6", ls="--", lw=0.8))
    for (px, py), lab in ((cfg.primitives.home_xy_m, "home"), (cfg.primitives.forward_xy_m, "forward")):
        ax.plot(px, py, "k+", ms=8)
        ax.text(px, py + 0.03, lab, fontsize=7, ha="center")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="experiments/table/topview.png")
    ap.add_argument("--lead", type=float, default=0.36)
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = EnvConfig()
    env = AirHockeyEnv(cfg)
    starts = [("stationary", (1.0, 0.0), (0.0, 0.0))] + [
        (f"lateral {v:.1f} m/s", (1.0, 0.45), (0.0, -v)) for v in (1.0, 1.2, 1.5)]
    run = jax.jit(lambda s: rollout(env, s, scripted_policy(args.lead)))
    fig, ax = plt.subplots(figsize=(9, 4.8))
    draw_table(ax, cfg)
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(starts)))
    for (label, p, v), col in zip(starts, colors):
        obs0, state = env.reset_to(jnp.array(p), jnp.array(v))
        traj = jax.device_get(run(state))
        m = traj["valid"]
        obs = np.concatenate([np.asarray(obs0)[None], traj["obs"][m]])
        ok = bool(traj["success"].any())
        ax.plot(obs[:, 0], obs[:, 1], "-", color=col, lw=1.5, label=f"puck, {label} ({'success' if ok else 'miss'})")
        ax.plot(obs[:, 4], obs[:, 5], "--", color=col, lw=1.2)
        ax.plot(*obs[0, :2], "o", color=col, ms=5)
    ax.plot([], [], "k--", lw=1.2, label="mallet (same colour)")
    ax.set(aspect="equal", xlabel="x, robot frame (m)", ylabel="y (m)", xlim=(0.0, 2.6), ylim=(-0.62, 0.62),
           title=f"Scripted episodes: forward when the puck is due within {args.lead:.2f} s")
    ax.plot(0, 0, "ks", ms=6)
    ax.text(0.02, 0.03, "robot base", fontsize=7)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
