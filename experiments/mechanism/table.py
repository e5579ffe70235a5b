"""The regimes side by side: Eq. 1's measured geometry at the untrained start against what Eq. 1
and the damped rule learned in 2000 episodes (experiments/mechanism/README.md).

    python experiments/mechanism/table.py [REGIME ...]     (default: every folder with both files)

Reads experiments/mechanism/<regime>/episodes.csv.gz (the run's per-episode table, conditions
`<name>@eq1` and `<name>@damped`) and mechanism.json (`analysis.mechanism` on Eq. 1's initial
readout, the damped rule's learned change as the timing direction). Prints the regimes' table
(measures averaged over the four encoding ranges) and, per range, the rank correlations of the
measures with Eq. 1's final success over the regimes; writes regimes.md (every regime and
condition) and measure_vs_success.png beside this file.
"""

import csv
import gzip
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RANGES = ["speed_0.7-0.9", "speed_0.7-1.2", "speed_0.7-1.5", "speed_0.5-2.0"]
TASKS = ["stationary", "lateral_constant", "speed_1.0-1.5", "speed_1.0-1.5_window_0.10"]
LAST = 100  # final success: the last 100 episodes, mean over seeds


def finals(path: str) -> dict:
    """{condition: final success} of a per-episode table."""
    rows = {}
    with gzip.open(path, "rt") as f:
        for r in csv.DictReader(f):
            rows.setdefault(r["condition"], {}).setdefault(int(r["seed"]), []).append((int(r["episode"]), r["success"] == "1"))
    out = {}
    for cond, seeds in rows.items():
        per = [np.mean([s for _, s in sorted(eps)[-LAST:]]) for eps in seeds.values()]
        out[cond] = float(np.mean(per))
    return out


def kappa(m: dict) -> float:
    """(sigma_v / |m|)^2: the policy's curvature along the timing direction v relative to that along
    u at a near-uniform policy (F ~ p (1 - p) <s s^T>, s . v of mean 0): gradient steps stable
    along u learn along v at this fraction of their rate."""
    return (m["sigma_v"] / m["mean_norm"]) ** 2


def ranks(x):
    return np.argsort(np.argsort(x)).astype(float)


def spearman(a, b) -> float:
    return float(np.corrcoef(ranks(np.asarray(a)), ranks(np.asarray(b)))[0, 1])


def main(regimes):
    data = {}
    for r in regimes:
        d = os.path.join(HERE, r)
        ep, me = os.path.join(d, "episodes.csv.gz"), os.path.join(d, "mechanism.json")
        if os.path.isfile(ep) and os.path.isfile(me):
            data[r] = (finals(ep), json.load(open(me))["conditions"])
    full = ["| regime | condition | Fisher share along u | kappa | rho | SNR along v | Eq. 1 final | damped final |",
            "|---|---|---|---|---|---|---|---|"]
    for r, (fin, mech) in data.items():
        for c in TASKS + RANGES:
            m = mech[c]["mean"]
            full.append(f"| {r} | {c} | {m['fisher_share_u']:.3f} | {kappa(m):.2g} | {m['rho']:.2g} | {m['snr_v']:.2f} | "
                        f"{100 * fin[f'{c}@eq1']:.1f} % | {100 * fin[f'{c}@damped']:.1f} % |")
    with open(os.path.join(HERE, "regimes.md"), "w") as f:
        f.write("# Every regime and condition (`python experiments/mechanism/table.py`)\n\n" + "\n".join(full) + "\n")
    mean = lambda mech, key: np.mean([key(mech[c]["mean"]) for c in RANGES])
    print("| regime | Fisher share along u | kappa | rho | Eq. 1: [0.7, 0.9] / [0.7, 1.2] / [0.7, 1.5] / [0.5, 2.0] "
          "| damped: the same |")
    print("|---|---|---|---|---|---|")
    for r, (fin, mech) in sorted(data.items(), key=lambda kv: -mean(kv[1][1], lambda m: m["fisher_share_u"])):
        e1 = " / ".join(f"{100 * fin[f'{c}@eq1']:.1f}" for c in RANGES)
        dm = " / ".join(f"{100 * fin[f'{c}@damped']:.1f}" for c in RANGES)
        print(f"| {r} | {mean(mech, lambda m: m['fisher_share_u']):.3f} | {mean(mech, kappa):.2g} | "
              f"{mean(mech, lambda m: m['rho']):.2g} | {e1} | {dm} |")
    print()
    print(f"Spearman rank correlation with Eq. 1's final success over the {len(data)} regimes, per range "
          "(1 - Fisher share along u / kappa / rho):")
    for c in RANGES:
        pts = [(1 - mech[c]["mean"]["fisher_share_u"], kappa(mech[c]["mean"]), mech[c]["mean"]["rho"], fin[f"{c}@eq1"])
               for fin, mech in data.values()]
        a, k, b, y = zip(*pts)
        print(f"- {c}: {spearman(a, y):.2f} / {spearman(k, y):.2f} / {spearman(b, y):.2f}")
    figure(data)


def figure(data):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    markers = dict(zip(RANGES, "osD^"))
    for i, (r, (fin, mech)) in enumerate(data.items()):
        color = f"C{i}"
        for c in RANGES:
            m, y = mech[c]["mean"], 100 * fin[f"{c}@eq1"]
            ax[0].scatter(1 - m["fisher_share_u"], y, color=color, marker=markers[c], label=r if c == RANGES[0] else None)
            ax[1].scatter(kappa(m), y, color=color, marker=markers[c])
    ax[0].set(xlabel="1 - Fisher share along u (the curvature off the common mode)", ylabel="Eq. 1 final success (%)")
    ax[1].set(xscale="log", xlabel="kappa = (sigma_v / |m|)^2 (curvature along v relative to u)")
    ax[0].legend(fontsize=7)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("regimes x the four encoding ranges (marker: o 0.7-0.9, s 0.7-1.2, D 0.7-1.5, ^ 0.5-2.0)")
    fig.tight_layout()
    fig.savefig(os.path.join(HERE, "measure_vs_success.png"), dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1:] or sorted(d for d in os.listdir(HERE) if os.path.isdir(os.path.join(HERE, d))))
