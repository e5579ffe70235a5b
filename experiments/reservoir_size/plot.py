"""The reservoir-size curves: final success (mean over seeds, IQR bars) and episodes to 90 %
against the number of reservoir neurons N, one line per condition, from the runs' own summary.json files (a run
directory or the file itself); prints the per-run table too.

    python experiments/reservoir_size/plot.py OUT.png RUN_DIR_OR_SUMMARY [...] [--title TEXT]
"""

import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(out: str, run_dirs: list[str], title: str | None = None) -> None:
    paths = [pathlib.Path(d) if pathlib.Path(d).is_file() else pathlib.Path(d) / "summary.json" for d in run_dirs]
    runs = sorted((json.loads(p.read_text()) for p in paths), key=lambda s: s["n_neurons"])
    names = list(runs[0]["conditions"])
    print("| N | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for s in runs:
        cells = []
        for c in names:
            r = s["conditions"][c]
            lo, hi = r["final_success_iqr"]
            cells.append(f"{100 * r['final_success_mean']:.1f} (IQR {100 * lo:.0f}-{100 * hi:.0f})")
        print(f"| {s['n_neurons']} | " + " | ".join(cells) + " |")
    fig, (ax, ax90) = plt.subplots(1, 2, figsize=(11, 3.8))
    n = [s["n_neurons"] for s in runs]
    for c in names:
        mean = [100 * s["conditions"][c]["final_success_mean"] for s in runs]
        # the bars span the IQR; a mean outside it (a skewed spread) gets no bar on that side
        iqr = [[max(0.0, 100 * (s["conditions"][c]["final_success_mean"] - s["conditions"][c]["final_success_iqr"][0])) for s in runs],
               [max(0.0, 100 * (s["conditions"][c]["final_success_iqr"][1] - s["conditions"][c]["final_success_mean"])) for s in runs]]
        line = ax.errorbar(n, mean, yerr=iqr, marker="o", capsize=3, label=c)
        # episodes until the seed-mean 30-episode moving average first reaches 90 %; never: no point
        e90 = [s["conditions"][c]["episodes_to_90pct"] for s in runs]
        if any(e is not None for e in e90):
            ax90.plot(n, [float("nan") if e is None else e for e in e90], marker="o", color=line[0].get_color(), label=c)
    for a in (ax, ax90):
        a.set_xscale("log", base=2)
        a.set_xticks(n, [str(v) for v in n])
        a.set_xlabel("reservoir neurons N")
    window = runs[0]["conditions"][names[0]]["final_window_episodes"]
    ax.set_ylabel(f"success, last {window} of {runs[0]['n_episodes']} episodes (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=7)
    ax.set_title(title or f"Eq. 1, lr = 2.5e-7 x 1020 / N, {runs[0]['n_seeds']} seeds (IQR bars)", fontsize=9)
    ax90.set_ylabel("episodes to 90 % (seed-mean moving average)")
    ax90.set_ylim(0, runs[0]["n_episodes"])
    ax90.set_title("episodes to 90 % (lines missing: never reached)", fontsize=9)
    ax90.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    args = sys.argv[2:]
    title = args[args.index("--title") + 1] if "--title" in args else None
    main(sys.argv[1], [a for i, a in enumerate(args) if a != "--title" and (i == 0 or args[i - 1] != "--title")], title)
