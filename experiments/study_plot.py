"""A study's settings side by side: final success (mean over seeds, IQR bars) per condition and
setting, one panel per rule, from the folders `split_study.py` filed (their summary.json).

    python experiments/study_plot.py OUT.png DEST TAG [TAG ...] [--title TEXT] [--xlabel TEXT]
"""

from __future__ import annotations

import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from split_study import SHORT  # noqa: E402


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("dest")
    p.add_argument("tags", nargs="+")
    p.add_argument("--title", default="")
    p.add_argument("--xlabel", default="setting")
    a = p.parse_args(argv)
    runs = [json.load(open(os.path.join(a.dest, t, "summary.json")))["conditions"] for t in a.tags]
    rules = sorted({name.split("@")[1] for name in runs[0]}, key=lambda r: r != "eq1")
    conds = list(dict.fromkeys(name.split("@")[0] for name in runs[0]))
    fig, axes = plt.subplots(1, len(rules), figsize=(5.2 * len(rules), 3.8), sharey=True, squeeze=False)
    x = np.arange(len(a.tags))
    for ax, rule in zip(axes[0], rules):
        for c in conds:
            rows = [r[f"{c}@{rule}"] for r in runs]
            mean = np.array([100 * r["final_success_mean"] for r in rows])
            lo = np.array([100 * r["final_success_iqr"][0] for r in rows])
            hi = np.array([100 * r["final_success_iqr"][1] for r in rows])
            # a mean outside its IQR (a collapsed seed) gets no bar on that side
            ax.errorbar(x, mean, yerr=[np.maximum(mean - lo, 0), np.maximum(hi - mean, 0)], marker="o", capsize=3,
                        label=SHORT.get(c, c))
        ax.set_xticks(x, a.tags)
        ax.set(title=f"{a.title} ({rule})".strip(), xlabel=a.xlabel, ylim=(0, 102))
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("success, last 100 episodes (%)")
    axes[0, -1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    from PIL import Image

    Image.open(a.out).convert("RGB").quantize(64).save(a.out, optimize=True)  # a 64-colour palette


if __name__ == "__main__":
    main()
