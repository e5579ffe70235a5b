"""Per-episode table, summary statistics and the Fig. 2 figures of a run (paper Fig. 2)."""

from __future__ import annotations

import csv
import io
import json
import os

import numpy as np

from airhockey_jax.catalogue import paper_targets
from airhockey_jax.running.rundir import atomic_write
from airhockey_jax.running.runner import Layout

SMOOTH_EPISODES = 30  # paper: 30-episode moving average
FINAL_EPISODES = 100  # final success rate over the last 100 episodes

def moving_average(x: np.ndarray, window: int = SMOOTH_EPISODES) -> np.ndarray:
    """Trailing moving average along the last axis (shorter window at the start)."""
    c = np.cumsum(np.asarray(x, np.float64), axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    n = np.minimum(np.arange(1, x.shape[-1] + 1), window)
    return out / n


def episodes_to_reach(curve: np.ndarray, threshold: float, window: int = SMOOTH_EPISODES):
    """First episode (1-based count) at which the smoothed curve reaches threshold, or None.

    Only episodes with a full smoothing window count (a lucky first episode is not "reached")."""
    idx = np.flatnonzero(curve >= threshold)
    idx = idx[idx >= min(window, len(curve)) - 1]
    return int(idx[0]) + 1 if idx.size else None


def summarize(names, success: np.ndarray) -> dict:
    """success (C, S, E) -> per condition: final success mean and IQR over seeds, and the
    episodes to 90 % / 95 % of the seed-mean smoothed success."""
    out = {}
    last = min(FINAL_EPISODES, success.shape[-1])
    for c, name in enumerate(names):
        final = success[c, :, -last:].mean(-1)
        smooth = moving_average(success[c].astype(np.float64))
        mean_curve = smooth.mean(0)
        per_seed = {t: [episodes_to_reach(s, t) for s in smooth] for t in (0.9, 0.95)}
        out[name] = {
            "final_success_mean": float(final.mean()),
            "final_success_iqr": [float(np.percentile(final, 25)), float(np.percentile(final, 75))],
            "final_window_episodes": int(last),
            "episodes_to_90pct": episodes_to_reach(mean_curve, 0.9),
            "episodes_to_95pct": episodes_to_reach(mean_curve, 0.95),
            "episodes_to_90pct_per_seed": per_seed[0.9],
            "episodes_to_95pct_per_seed": per_seed[0.95],
        }
    return out


def policy_statistics(traj: dict, dt_s: float, contact_distance_m: float) -> dict:
    """Fig. 2a/b as numbers, for the evaluation episodes of one condition (arrays (..., T) over
    seeds and episodes; `valid` marks the steps of an episode):

    - contact time: the first step whose mallet-puck distance is at most `contact_distance_m`
      (Eq. 2's contact), in s from the episode start; its mean and standard deviation over the
      episodes with a contact (Fig. 2a's spread);
    - miss rate: the share of episodes without a contact;
    - policy entropy: H(p) = -p log2 p - (1 - p) log2 (1 - p) of P(forward), in bits, averaged
      over all valid steps (Fig. 2b's sharpening; 1 bit is a coin flip, 0 a fixed action);
    - action switches: the steps whose action differs from the step before, per episode.
    """
    d, p, v, a = (np.asarray(traj[k]) for k in ("distance_m", "p_forward", "valid", "action"))
    T = d.shape[-1]
    d, p, v, a = (x.reshape(-1, T) for x in (d, p, v.astype(bool), a))
    touch = v & (d <= contact_distance_m)
    hit = touch.any(-1)
    t_contact = np.argmax(touch, -1)[hit] * dt_s
    q = np.clip(p[v].astype(np.float64), 1e-12, 1 - 1e-12)
    entropy = -(q * np.log2(q) + (1 - q) * np.log2(1 - q))
    switches = (v[:, 1:] & (a[:, 1:] != a[:, :-1])).sum(-1)
    return {
        "contact_time_mean_s": float(t_contact.mean()) if hit.any() else None,
        "contact_time_std_s": float(t_contact.std()) if hit.any() else None,
        "miss_rate": float(1.0 - hit.mean()),
        "policy_entropy_bits": float(entropy.mean()),
        "action_switches_per_episode": float(switches.mean()),
    }


def paper_comparison(conditions: dict, success: np.ndarray, names) -> list:
    """One row per condition the paper reports: its figure next to ours.

    Ours: final success (mean over seeds of the last FINAL_EPISODES) and the first episode at
    which the seed-mean 30-episode moving average reaches the paper's level. Reproduction targets:
    final within 5 points, episodes within a factor of 2. The paper's figures are those declared
    beside each condition in conf/conditions.yaml.
    """
    rows, paper = [], paper_targets()
    for c, name in enumerate(names):
        if name not in paper:
            continue
        level, episodes, wording = paper[name]
        mean_curve = moving_average(success[c].astype(np.float64)).mean(0)
        ours = conditions[name]["final_success_mean"]
        reached = episodes_to_reach(mean_curve, level - 1e-9)
        row = {"condition": name, "paper": wording, "paper_level": level, "paper_episodes": episodes,
               "final_success": ours, "final_iqr": conditions[name]["final_success_iqr"],
               "final_gap_points": round(100 * (ours - level), 1), "final_within_5_points": abs(ours - level) <= 0.05,
               "episodes_to_paper_level": reached, "best_smoothed": float(mean_curve[min(SMOOTH_EPISODES, len(mean_curve)) - 1:].max())}
        if episodes is not None:
            row["episodes_within_factor_2"] = reached is not None and reached <= 2 * episodes
        rows.append(row)
    return rows


def paper_table(rows: list) -> str:
    """Markdown table of `paper_comparison` rows."""
    out = ["| condition | paper | ours: final success (IQR over seeds) | gap (points) | ours: episodes to the paper's level | within targets |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        ep = r["episodes_to_paper_level"]
        ep_txt = f"{ep}" if ep is not None else f"not reached (best {100 * r['best_smoothed']:.0f} %)"
        ok = ["final yes" if r["final_within_5_points"] else "final no"]
        if "episodes_within_factor_2" in r:
            ok.append("episodes yes" if r["episodes_within_factor_2"] else "episodes no")
        out.append(f"| {r['condition']} | {r['paper']} | {100 * r['final_success']:.1f} % "
                   f"({100 * r['final_iqr'][0]:.0f}-{100 * r['final_iqr'][1]:.0f}) | {r['final_gap_points']:+.1f} | "
                   f"{ep_txt} | {', '.join(ok)} |")
    return "\n".join(out) + "\n"


def episodes_csv(names, metrics) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["condition", "seed", "episode", "success", "return", "length"])
    C, S, E = metrics["success"].shape
    for c in range(C):
        for s in range(S):
            for e in range(E):
                w.writerow([names[c], s, e, int(metrics["success"][c, s, e]),
                            f"{float(metrics['ret'][c, s, e]):.4f}", int(metrics["length"][c, s, e])])
    return buf.getvalue()



def plot_learning_curves(names, panels, success, path, untrained=None, rows=None):
    """Fig. 2c: mean and inter-quartile band over seeds of the smoothed success, a panel each;
    the paper's target of each condition it reports as a star (at the episode by which the paper
    reaches it, else at the end) on a dotted line, and `untrained` ({name: success}, the
    untrained agent's evaluation) as a dashed line: a curve means learning only above it.
    `rows`: [(label, success, untrained)] draws one row of panels per rule instead (same conditions)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = rows or [(None, success, untrained)]
    order = list(dict.fromkeys(panels))
    fig, axes = plt.subplots(len(rows), len(order), figsize=(6 * len(order), 4 * len(rows)), squeeze=False, sharey=True)
    targets = paper_targets()
    for r, (label, succ, chance) in enumerate(rows):
        ep = np.arange(1, succ.shape[-1] + 1)
        for c, name in enumerate(names):
            ax = axes[r, order.index(panels[c])]
            smooth = moving_average(succ[c].astype(np.float64))
            lo, hi = np.percentile(smooth, [25, 75], axis=0)
            (line,) = ax.plot(ep, smooth.mean(0), label=name)
            ax.fill_between(ep, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
            if chance is not None and name in chance:
                ax.axhline(chance[name], color=line.get_color(), ls="--", lw=0.9)
            if name in targets:
                level, episodes, _ = targets[name]
                ax.axhline(level, color=line.get_color(), ls=":", lw=0.8)
                ax.plot([episodes or ep[-1]], [level], marker="*", ms=11, color=line.get_color(), mec="k", mew=0.5)
        for ax, title in zip(axes[r], order):
            ax.set(xlabel="episode", ylim=(-0.02, 1.02), title=title if label is None else f"{title}: {label}")
            ax.legend(fontsize=8, loc="lower right")
            ax.grid(alpha=0.3)
        axes[r, 0].set_ylabel(f"success ({SMOOTH_EPISODES}-episode moving average)")
    if any(row[2] is not None for row in rows):
        fig.text(0.5, 0.005, "dashed: the untrained agent's evaluation; star and dotted: the paper's figure",
                 ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)


def plot_policy(names, before, after, dt_s, path):
    """Fig. 2a (mallet-puck distance) and 2b (forward probability) before (dashed) / after (solid)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    C = len(names)
    fig, axes = plt.subplots(2, C, figsize=(4 * C, 5.5), squeeze=False, sharex=True)
    for c, name in enumerate(names):
        for traj, style, label in ((before, "--", "before"), (after, "-", "after")):
            d, p, v = traj["distance_m"][c], traj["p_forward"][c], traj["valid"][c]  # (S, K, T)
            t = np.arange(d.shape[-1]) * dt_s
            for s in range(min(d.shape[0], 3)):
                for k in range(min(d.shape[1], 2)):
                    m = v[s, k].astype(bool)
                    lbl = label if s == 0 and k == 0 else None
                    color = "tab:gray" if label == "before" else "tab:blue"
                    axes[0, c].plot(t[m], d[s, k][m], style, color=color, alpha=0.7, lw=1, label=lbl)
                    axes[1, c].plot(t[m], p[s, k][m], style, color=color, alpha=0.7, lw=1, label=lbl)
        axes[0, c].axhline(0.08, color="k", lw=0.5)
        axes[0, c].set(title=name, ylabel="mallet-puck distance (m)")
        axes[1, c].set(xlabel="time in episode (s)", ylabel="P(forward)", ylim=(-0.02, 1.02))
        axes[0, c].legend(fontsize=8)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)



def write_all(layout: Layout, out_dir, metrics, before, after, wall_s, write=True, gzip_episodes=False,
              extra=None) -> dict:
    """The run's summary (and, with `write`, its files); `extra`: more summary entries."""
    names = list(layout.conditions)
    before_summ, before_traj = before
    after_summ, after_traj = after
    summary = {
        "name": layout.name,
        "n_seeds": layout.n_seeds,
        "n_episodes": layout.n_episodes,
        "n_neurons": layout.n_neurons,
        "wall_s": round(float(wall_s), 2),
        "conditions": summarize(names, metrics["success"]),
        "evaluation": {
            name: {"success_before": float(np.mean(before_summ["success"][c])),
                   "success_after": float(np.mean(after_summ["success"][c])),
                   "length_before": float(np.mean(before_summ["length"][c])),
                   "length_after": float(np.mean(after_summ["length"][c]))}
            for c, name in enumerate(names)
        },
    }
    summary["policy"] = {  # Fig. 2a/b as numbers
        name: {when: policy_statistics({k: traj[k][c] for k in traj}, layout.control_dt_s, layout.contact_distance_m)
               for when, traj in (("before", before_traj), ("after", after_traj))}
        for c, name in enumerate(names)
    }
    summary["paper_comparison"] = paper_comparison(summary["conditions"], metrics["success"], names)
    summary.update(extra or {})
    if not write:
        return summary
    if summary["paper_comparison"]:
        atomic_write(os.path.join(out_dir, "paper_comparison.md"), paper_table(summary["paper_comparison"]))
    episodes = "episodes.csv.gz" if gzip_episodes else "episodes.csv"
    atomic_write(os.path.join(out_dir, episodes), episodes_csv(names, metrics), compress=gzip_episodes)
    atomic_write(os.path.join(out_dir, "summary.json"), json.dumps(summary, indent=1))
    untrained = {name: v["success_before"] for name, v in summary["evaluation"].items()}
    plot_learning_curves(names, list(layout.panels), metrics["success"], os.path.join(out_dir, "fig2c_learning_curves.png"),
                         untrained)
    plot_policy(names, before_traj, after_traj, layout.control_dt_s, os.path.join(out_dir, "fig2ab_policy.png"))
    return summary
