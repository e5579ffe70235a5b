"""Figures of the model: the table's top view and the reservoir's activity.

    python -m airhockey_jax.viz --out experiments/table/topview.png
    python -m airhockey_jax.viz --reservoir experiments/reservoir/activity.png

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
from airhockey_jax.env import AirHockeyEnv, rollout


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


def reservoir_activity(path: str, lead_s: float, seed: int = 0):
    """Spike counts of a default 1020-neuron reservoir along scripted episodes, as a figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from airhockey_jax.agent import encoder as enc
    from airhockey_jax.agent.agent import Agent
    from airhockey_jax.config import AgentConfig

    cfg, agent_cfg = EnvConfig(), AgentConfig()
    env = AirHockeyEnv(cfg)
    rcfg = agent_cfg.reservoir
    agent = Agent(agent_cfg, cfg.control_dt_s)
    params = agent.init_reservoir(jax.random.key(seed))
    eparams = enc.make_params(agent_cfg.encoder, cfg.table, 1.5)

    def episode_counts(p, v):
        obs0, state = env.reset_to(p, v)
        traj = rollout(env, state, scripted_policy(lead_s))
        obs = jnp.concatenate([obs0[None], traj["obs"][:-1]])
        body = lambda st, o: agent.observe(st, o, params, eparams)
        return jax.lax.scan(body, agent.reset(obs0, params, eparams), obs)[1], traj["valid"]

    starts = [((1.0, 0.0), (0.0, 0.0)), ((1.0, 0.45), (0.0, -1.0)), ((1.0, 0.45), (0.0, -1.5))]
    counts, valid = jax.jit(jax.vmap(episode_counts))(jnp.array([s[0] for s in starts]), jnp.array([s[1] for s in starts]))
    counts, valid = np.asarray(counts), np.asarray(valid)
    rates = counts / cfg.control_dt_s  # (episode, step, neuron) Hz
    per_neuron = np.concatenate([rates[e][valid[e]] for e in range(len(starts))])  # (steps, N)
    mean_rate = per_neuron.mean(0)
    bound = 1000.0 / (rcfg.refractory_ms + rcfg.dt_ms)
    stats = dict(mean_rate_hz=float(per_neuron.mean()), max_window_rate_hz=float(per_neuron.max()),
                 frac_ever_active=float((per_neuron.max(0) > 0).mean()),
                 frac_active_per_step=float((per_neuron > 0).mean()), refractory_bound_hz=bound)
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    order = np.argsort(-mean_rate)[::4]
    axes[0].imshow(rates[1][valid[1]][:, order].T, aspect="auto", cmap="Greys", interpolation="nearest",
                   extent=(0, valid[1].sum() * cfg.control_dt_s, len(order), 0))
    axes[0].set(xlabel="time (s), lateral launch 1.0 m/s", ylabel="neuron (every 4th, by mean rate)",
                title="spike counts per 20 ms window")
    axes[1].hist(mean_rate, bins=40, color="tab:blue")
    axes[1].set(xlabel="mean rate over the episodes (Hz)", ylabel="neurons",
                title=f"mean {stats['mean_rate_hz']:.0f} Hz, {100 * stats['frac_ever_active']:.0f} % ever active")
    for e, (p, v) in enumerate(starts):
        t = np.arange(valid[e].sum()) * cfg.control_dt_s
        axes[2].plot(t, rates[e][valid[e]].mean(1), label=f"puck {p}, v {v}")
    axes[2].axhline(bound, color="k", ls=":", lw=0.8)
    axes[2].set(xlabel="time in episode (s)", ylabel="population mean rate (Hz)", yscale="log",
                title=f"refractory bound {bound:.0f} Hz (dotted)")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}: {stats}")
    return stats


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="experiments/table/topview.png")
    ap.add_argument("--lead", type=float, default=0.36)
    ap.add_argument("--reservoir", default=None, help="write the reservoir-activity figure here instead")
    args = ap.parse_args(argv)
    if args.reservoir:
        reservoir_activity(args.reservoir, args.lead)
        return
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
