"""The set-up screen's tables (experiments/setup/README.md): per program and rule, each
condition's final success over the last 100 episodes (mean over seeds), the episode at which the
seed-mean 30-episode moving average first reaches the paper's level (`@N`), and how many of the
paper's 8 Fig. 2c targets the rule meets: final within 5 points and, where the paper names an
episode count, its level reached within twice it (`results.paper_comparison`'s targets).

    python experiments/setup/table.py SCREEN_DIR [PROGRAM ...]

SCREEN_DIR holds `<program>_episodes.csv.gz`, as `screen.sh` writes them. Conditions named in
conf/conditions.yaml score against the figure declared there; `_window_0.10_y` and the speed set
stand in for the window and [1.0, 1.5] in a second count.
"""

import collections
import csv
import gzip
import os
import sys

import numpy as np

from airhockey_jax.analysis.results import FINAL_EPISODES, episodes_to_reach, moving_average
from airhockey_jax.catalogue import paper_targets

PAPER_8 = ("stationary", "lateral_constant", "speed_1.0-1.5", "speed_1.0-1.5_window_0.10", "speed_0.7-0.9",
           "speed_0.7-1.2", "speed_0.7-1.5", "speed_0.5-2.0")


def load(path: str):
    """{(condition, rule): (seeds, episodes) success array}."""
    rows = collections.defaultdict(dict)
    with gzip.open(path, "rt") as f:
        for r in csv.DictReader(f):
            rows[r["condition"]][(int(r["seed"]), int(r["episode"]))] = int(r["success"])
    out = {}
    for cond, cells in rows.items():
        seeds = 1 + max(s for s, _ in cells)
        eps = 1 + max(e for _, e in cells)
        a = np.zeros((seeds, eps))
        for (s, e), v in cells.items():
            a[s, e] = v
        name, rule = cond.split("@") if "@" in cond else (cond, "")
        out[(name, rule)] = a
    return out


def score(name: str, success: np.ndarray):
    """(final mean, episode the paper's level is reached or None, target met)."""
    level, episodes, _ = paper_targets()[name]
    final = success[:, -FINAL_EPISODES:].mean()
    reached = episodes_to_reach(moving_average(success).mean(0), level - 1e-9)
    ok = abs(final - level) <= 0.05 and (episodes is None or (reached is not None and reached <= 2 * episodes))
    return final, reached, ok


def main(folder: str, programs) -> None:
    for prog in programs:
        data = load(os.path.join(folder, f"{prog}_episodes.csv.gz"))
        names = list(dict.fromkeys(n for n, _ in data))
        rules = list(dict.fromkeys(r for _, r in data))
        print(f"\n## {prog}\n| rule | met (of 8) | " + " | ".join(names) + " |\n|---|---|" + "---|" * len(names))
        for r in rules:
            cells, met = [], {}
            for n in names:
                final, reached, ok = score(n, data[(n, r)])
                met[n] = ok
                low = int((data[(n, r)][:, -FINAL_EPISODES:].mean(1) < 0.5).sum())
                cells.append(f"{100 * final:.1f}" + (f"@{reached}" if reached else "") + (" *" if ok else "")
                             + (f" ({low} below 50 %)" if low else ""))
            print(f"| {r} | {sum(met[n] for n in PAPER_8 if n in met)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    folder = sys.argv[1]
    progs = sys.argv[2:] or sorted(f[:-len("_episodes.csv.gz")] for f in os.listdir(folder) if f.endswith("_episodes.csv.gz"))
    main(folder, progs)
