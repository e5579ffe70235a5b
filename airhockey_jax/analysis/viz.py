"""Figures of the model: the table's top view, the reservoir's activity, videos of an agent, Fig. 2c of reports.

    python -m airhockey_jax.analysis.viz table --out experiments/table/topview.png
    python -m airhockey_jax.analysis.viz reservoir --out experiments/reservoir/activity.png
    python -m airhockey_jax.analysis.viz video outputs/<run> --condition NAME --seed 0 --episodes 4 [--untrained]
    python -m airhockey_jax.analysis.viz fig2c "LABEL=REPORT_DIR+REPORT_DIR" [...] --out FIG.png

`video` replays a finished run's own evaluation episodes of one agent (its checkpoint, its
evaluation keys) and draws them from the recorded trajectory with matplotlib: a GIF, and an MP4
where imageio-ffmpeg is installed (`pip install -e '.[video]'`).

`fig2c` draws the learning curves of committed reports (`analysis.report`), a row of panels per
rule, with the paper's targets and the untrained agent's evaluation (`results.plot_learning_curves`).

A scripted policy switches to the forward primitive when the puck is due at the centre line
within `--lead` seconds (the timing the agent must learn); one episode per start condition.
"""

from __future__ import annotations

import argparse
import os

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.analysis.saved import lane_trajectory, read_run
from airhockey_jax.config import EnvConfig
from airhockey_jax.physics.geometry import table_bounds_robot
from airhockey_jax.task.env import AirHockeyEnv, play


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


def lateral_start(speed_mps: float):
    """(xy, vxy) of the declared lateral launch (conf/conditions.yaml) at `speed_mps`, robot frame."""
    from airhockey_jax.catalogue import conditions

    c = conditions()["lateral_constant"]
    h = np.deg2rad(c["heading_deg"])
    return (c["x_m"], c["y_m"]), (round(speed_mps * np.cos(h), 6), round(speed_mps * np.sin(h), 6))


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
        traj = play(env, state, scripted_policy(lead_s))
        obs = jnp.concatenate([obs0[None], traj["obs"][:-1]])
        body = lambda st, o: agent.observe(st, o, params, eparams)
        return jax.lax.scan(body, agent.reset(obs0, params, eparams), obs)[1], traj["valid"]

    starts = [((1.0, 0.0), (0.0, 0.0)), lateral_start(1.0), lateral_start(1.5)]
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



def window_counts(filtered: np.ndarray, decay: float) -> np.ndarray:
    """Spike counts per control window (T, N) from the filtered counts s_t = decay s_{t-1} + n_t."""
    prev = np.concatenate([np.zeros_like(filtered[:1]), filtered[:-1]])
    return np.maximum(np.rint(filtered - decay * prev), 0)


def render_episodes(run, traj, episodes, title: str, raster_neurons: int = 64, dpi: int = 72):
    """RGB frames (uint8, H x W x 3), one per control step of each episode: the table from above
    with puck, mallet and arm, P(forward) and the action so far, and a raster of the spike
    counts of `raster_neurons` reservoir neurons (an even sample) per 20 ms window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patches as mp
    import matplotlib.pyplot as plt

    from airhockey_jax.physics import arm as arm_lib

    cfg = run.env
    decay = float(np.exp(-1.0 / run.agent.readout.filter_frames))
    n = traj["filtered"].shape[-1]
    sample = np.linspace(0, n - 1, min(raster_neurons, n)).astype(int)
    T = traj["valid"].shape[1]
    t_axis = np.arange(T) * cfg.control_dt_s
    fig = plt.figure(figsize=(6.0, 6.0), dpi=dpi)  # 432 x 432 px at 72 dpi: whole MP4 macro blocks
    grid = fig.add_gridspec(3, 1, height_ratios=[3.0, 1.0, 1.2], hspace=0.45)
    ax, ax_p, ax_r = (fig.add_subplot(grid[i]) for i in range(3))
    draw_table(ax, cfg)
    ax.set(aspect="equal", xlim=(-0.1, 2.6), ylim=(-0.62, 0.62), xticks=[], yticks=[])
    puck = ax.add_patch(mp.Circle((0, 0), cfg.table.puck_radius_m, fc="tab:red", ec="k", zorder=5))
    mallet = ax.add_patch(mp.Circle((0, 0), cfg.table.mallet_radius_m, fc="tab:blue", ec="k", zorder=6))
    (links,) = ax.plot([], [], "-o", color="0.25", lw=3, ms=4, zorder=4)
    (trail,) = ax.plot([], [], "-", color="tab:red", lw=0.8, alpha=0.5)
    label = ax.set_title("", fontsize=9)
    (p_line,) = ax_p.plot([], [], color="tab:blue", lw=1.2, label="P(forward)")
    (a_line,) = ax_p.step([], [], where="post", color="k", lw=0.8, label="action (1 = forward)")
    ax_p.set(xlim=(0, t_axis[-1] + cfg.control_dt_s), ylim=(-0.05, 1.05), ylabel="policy")
    ax_p.tick_params(labelsize=7)
    ax_p.legend(fontsize=6, loc="upper right")
    raster = ax_r.imshow(np.zeros((len(sample), T)), aspect="auto", cmap="Greys", vmin=0, vmax=3,
                         interpolation="nearest", extent=(0, T * cfg.control_dt_s, len(sample), 0))
    ax_r.set(xlabel="time in episode (s)", ylabel=f"{len(sample)} neurons")
    ax_r.tick_params(labelsize=7)
    frames = []
    for e in episodes:
        valid = traj["valid"][e]
        joints = np.asarray(arm_lib.joint_positions(jnp.asarray(traj["qpos_arm"][e]), cfg.arm))
        counts = window_counts(traj["filtered"][e], decay)[:, sample].T
        hit = bool(traj["success"][e].any())
        for t in np.flatnonzero(valid):
            obs = traj["obs"][e, t]
            puck.center, mallet.center = (obs[0], obs[1]), (obs[4], obs[5])
            links.set_data(joints[t, :, 0], joints[t, :, 1])
            trail.set_data(traj["obs"][e, : t + 1, 0], traj["obs"][e, : t + 1, 1])
            act = "forward" if traj["action"][e, t] else "home"
            outcome = (" - success" if hit else " - miss") if t == np.flatnonzero(valid)[-1] else ""
            label.set_text(f"{title}, episode {e}: t = {t_axis[t]:.2f} s, {act}{outcome}")
            p_line.set_data(t_axis[: t + 1], traj["p_forward"][e, : t + 1])
            a_line.set_data(t_axis[: t + 1], traj["action"][e, : t + 1])
            shown = np.where(np.arange(T)[None, :] <= t, counts, 0)
            raster.set_data(shown)
            fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return frames


def write_video(run_dir: str, out: str | None = None, condition=None, seed=None, episodes: int = 4,
                untrained: bool = False, fps: float = 25.0, raster_neurons: int = 64, log=print,
                compilation_cache: bool = False) -> list:
    """GIF (and MP4 where imageio-ffmpeg is installed) of a run's evaluation episodes of one lane;
    returns the written paths. fps 25 plays the 50 Hz control steps at half speed."""
    from airhockey_jax.config import ConfigError

    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if fps <= 0:
        raise ConfigError(f"fps must be positive, got {fps}")

    run = read_run(run_dir)
    if episodes > run.eval_episodes:  # before anything loads or compiles
        raise ConfigError(f"the run has {run.eval_episodes} evaluation episode(s) per lane; asked for {episodes}")
    run, name, seed, summ, traj = lane_trajectory(run_dir, condition, seed, untrained, compilation_cache, run)
    title = f"{name}, seed {seed}, {'untrained' if untrained else 'trained'}"
    frames = render_episodes(run, traj, range(episodes), title, raster_neurons)
    base = out or os.path.join(run_dir, "videos", f"{name}_seed{seed}{'_untrained' if untrained else ''}")
    base = base[:-4] if base.endswith((".gif", ".mp4")) else base
    os.makedirs(os.path.dirname(os.path.abspath(base)), exist_ok=True)
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    tmp = f"{base}.tmp{os.getpid()}.gif"
    images[0].save(tmp, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0, optimize=True)
    os.replace(tmp, base + ".gif")
    paths = [base + ".gif"]
    try:
        import imageio.v2 as imageio

        tmp = f"{base}.tmp{os.getpid()}.mp4"
        imageio.mimwrite(tmp, frames, fps=fps, macro_block_size=8)
        os.replace(tmp, base + ".mp4")
        paths.append(base + ".mp4")
    except ImportError:
        log("no MP4: it needs imageio and imageio-ffmpeg (pip install -e '.[video]'); wrote the GIF only")
    log(f"wrote {', '.join(paths)}: {len(frames)} frames, success {summ['success'][:episodes].mean():.2f} "
        f"over {episodes} episode(s)")
    return paths


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="figure", required=True)
    p_table = sub.add_parser("table", help="scripted episodes on the table, from above (PNG)")
    p_table.add_argument("--out", default="experiments/table/topview.png")
    p_table.add_argument("--lead", type=float, default=0.30)
    p_res = sub.add_parser("reservoir", help="the reservoir's activity on scripted episodes (PNG)")
    p_res.add_argument("--out", default="experiments/reservoir/activity.png")
    p_res.add_argument("--lead", type=float, default=0.30)
    p_vid = sub.add_parser("video", help="evaluation episodes of one agent of a finished run (GIF, MP4)")
    p_vid.add_argument("run_dir")
    p_vid.add_argument("--condition", help="default: the run's first condition")
    p_vid.add_argument("--seed", type=int, help="seed index in the run (default 0)")
    p_vid.add_argument("--episodes", type=int, default=4)
    p_vid.add_argument("--untrained", action="store_true", help="the agent's initial readout instead of the trained one")
    p_vid.add_argument("--fps", type=float, default=25.0, help="frames per second (the control runs at 50)")
    p_vid.add_argument("--out", help="output path without extension (default RUN_DIR/videos/<condition>_seed<i>)")
    p_fig = sub.add_parser("fig2c", help="Fig. 2c from reports (their episodes.csv.gz and summary.json), a row per report")
    p_fig.add_argument("reports", nargs="+",
                       help="report folders (`analysis.report --out`), each [LABEL=]DIR or [LABEL=]DIR+DIR (one row)")
    p_fig.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.figure == "fig2c":
        from airhockey_jax.config import ConfigError

        try:
            fig2c(args.reports, args.out)
        except ConfigError as e:
            ap.error(str(e))
        return
    if args.figure == "video":
        from airhockey_jax.config import ConfigError

        try:
            write_video(args.run_dir, args.out, args.condition, args.seed, args.episodes, args.untrained, args.fps,
                        compilation_cache=True)
        except ConfigError as e:
            ap.error(str(e))
        return
    if args.figure == "reservoir":
        reservoir_activity(args.out, args.lead)
        return
    top_view(args.out, args.lead)


def top_view(path: str, lead_s: float):
    """Scripted episodes from four starts on the table, from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = EnvConfig()
    env = AirHockeyEnv(cfg)
    starts = [("stationary", (1.0, 0.0), (0.0, 0.0))] + [
        (f"lateral {v:.1f} m/s", *lateral_start(v)) for v in (1.0, 1.2, 1.5)]
    run = jax.jit(lambda s: play(env, s, scripted_policy(lead_s)))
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
           title=f"Scripted episodes: forward when the puck is due within {lead_s:.2f} s")
    ax.plot(0, 0, "ks", ms=6)
    ax.text(0.02, 0.03, "robot base", fontsize=7)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=130)
    print(f"wrote {path}")


def success_grid(rows):
    """(condition names in table order, success (C, S, E) bool) of per-episode rows as
    `results.episodes_csv` writes them (dicts of its columns)."""
    names = list(dict.fromkeys(r["condition"] for r in rows))
    n_seeds = 1 + max(int(r["seed"]) for r in rows)
    n_ep = 1 + max(int(r["episode"]) for r in rows)
    success = np.zeros((len(names), n_seeds, n_ep), bool)
    index = {n: i for i, n in enumerate(names)}
    for r in rows:
        success[index[r["condition"]], int(r["seed"]), int(r["episode"])] = r["success"] == "1"
    return names, success


def read_report(report_dir: str):
    """(condition names, success (C, S, E) bool, the untrained agent's success per condition) of
    a report folder (`analysis.report`: episodes.csv.gz and summary.json) or a run directory."""
    import csv
    import gzip
    import json

    from airhockey_jax.config import ConfigError

    table = next((os.path.join(report_dir, f) for f in ("episodes.csv.gz", "episodes.csv")
                  if os.path.isfile(os.path.join(report_dir, f))), None)
    summary = os.path.join(report_dir, "summary.json")
    if table is None or not os.path.isfile(summary):
        raise ConfigError(f"{report_dir} holds no episodes.csv(.gz) and summary.json (a report or run directory)")
    with (gzip.open(table, "rt") if table.endswith(".gz") else open(table)) as f:
        names, success = success_grid(list(csv.DictReader(f)))
    with open(summary) as f:
        ev = json.load(f).get("evaluation", {})
    return names, success, {n: v["success_before"] for n, v in ev.items()}


def fig2c(reports, path: str):
    """Fig. 2c of one or more reports of the same conditions, a row each: `LABEL=DIR` or `DIR`
    (labelled by its folder name), DIR also `DIR1+DIR2` (one rule's reports side by side); the
    paper's targets and each report's untrained agent as in `results.plot_learning_curves`."""
    from airhockey_jax.analysis.results import plot_learning_curves
    from airhockey_jax.catalogue import conditions
    from airhockey_jax.config import ConfigError

    rows, names = [], None
    for item in reports:
        label, _, d = item.rpartition("=") if "=" in item else (os.path.basename(os.path.normpath(item)), "", item)
        parts = [read_report(one) for one in d.split("+")]  # DIR1+DIR2: one rule's reports side by side
        if len({p[1].shape[1:] for p in parts}) > 1:
            raise ConfigError(f"{d}: the reports differ in seeds or episodes")
        n = [x for p in parts for x in p[0]]
        success = np.concatenate([p[1] for p in parts])
        before = {k: v for p in parts for k, v in p[2].items()}
        if names is not None and n != names:
            raise ConfigError(f"{d} has conditions {n}, not the first report's {names}")
        names = names or n
        rows.append((label, success, before))
    declared = conditions()
    panels = [declared.get(n, {}).get("panel", "") or "conditions" for n in names]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    plot_learning_curves(names, panels, None, path, rows=rows)


if __name__ == "__main__":
    main()
