"""File a study's run (from `experiments/studies_full_scale.sh`) into one folder per setting.

    python experiments/split_study.py RUN_DIR DEST [--tags cv0 cv0.1 ...] [--out-table TABLE.md]

RUN_DIR holds the run's episodes.csv(.gz), summary.json and config.yaml. A condition named
`<condition>_<tag>@<rule>` goes to DEST/<tag>/ as `<condition>@<rule>`; without --tags the whole
run goes to DEST/. Each folder gets episodes.csv.gz, summary.json (the run's statistics of its
conditions, its evaluation, the run's config fingerprint keys) and fig2c_learning_curves.png
(a row per rule, the paper's targets and the untrained agent's line, as a 64-colour PNG). Prints (and with
--out-table writes) a markdown table: final success per setting, rule and condition.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import json
import os

import numpy as np

from airhockey_jax.analysis.results import plot_learning_curves
from airhockey_jax.analysis.viz import success_grid
from airhockey_jax.catalogue import conditions as declared

SHORT = {"stationary": "stationary", "lateral_constant": "lateral", "speed_1.0-1.5": "[1.0, 1.5]",
         "speed_1.0-1.5_window_0.10": "window", "speed_0.7-0.9": "[0.7, 0.9]", "speed_0.7-1.2": "[0.7, 1.2]",
         "speed_0.7-1.5": "[0.7, 1.5]", "speed_0.5-2.0": "[0.5, 2.0]"}


def read(run_dir: str):
    path = os.path.join(run_dir, "episodes.csv.gz")
    opener = (lambda: gzip.open(path, "rt")) if os.path.exists(path) else (lambda: open(os.path.join(run_dir, "episodes.csv")))
    with opener() as f:
        rows = list(csv.DictReader(f))
    with open(os.path.join(run_dir, "summary.json")) as f:
        summary = json.load(f)
    config = os.path.join(run_dir, "config.yaml")
    if os.path.exists(config):  # the reservoir's size, for the size curve (experiments/reservoir_size/plot.py)
        import yaml

        with open(config) as f:
            summary["n_neurons"] = yaml.safe_load(f)["agent"]["reservoir"]["n_neurons"]
    return rows, summary


def split_name(name: str, tags):
    """(base condition, rule, tag) of `<base>_<tag>@<rule>` (tag None without tags)."""
    cond, _, rule = name.partition("@")
    if not tags:
        return cond, rule, None
    for tag in sorted(tags, key=len, reverse=True):
        if cond.endswith(f"_{tag}"):
            return cond[: -len(tag) - 1], rule, tag
    return None


def file_setting(rows, summary, names, dest: str, source: str):
    """One setting's folder: rows renamed, statistics, evaluation, figure."""
    os.makedirs(dest, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["condition", "seed", "episode", "success", "return", "length"])
    for r in rows:
        if r["condition"] in names:
            w.writerow([names[r["condition"]], r["seed"], r["episode"], r["success"], r["return"], r["length"]])
    with gzip.open(os.path.join(dest, "episodes.csv.gz"), "wt") as f:
        f.write(buf.getvalue())
    cond = {new: summary["conditions"][old] for old, new in names.items()}
    ev = {new: summary.get("evaluation", {}).get(old) for old, new in names.items() if old in summary.get("evaluation", {})}
    out = {"source_run": source, "n_neurons": summary.get("n_neurons"), "n_seeds": summary.get("n_seeds"),
           "n_episodes": summary.get("n_episodes"),
           "conditions": cond, "evaluation": ev, "wall_s_of_the_run": summary.get("wall_s")}
    with open(os.path.join(dest, "summary.json"), "w") as f:
        json.dump(out, f, indent=1)
    # the figure: a row per rule over the base conditions
    new = list(names.values())
    bases = list(dict.fromkeys(n.partition("@")[0] for n in new))
    rules = list(dict.fromkeys(n.partition("@")[2] for n in new))
    all_names, success = success_grid(rows)
    succ = {new_name: success[all_names.index(old)] for old, new_name in names.items()}
    grid_rows = [(rule, np.stack([succ[f"{b}@{rule}"] for b in bases]),
                  {b: ev[f"{b}@{rule}"]["success_before"] for b in bases if ev.get(f"{b}@{rule}")}) for rule in rules]
    panels = [declared().get(b, {}).get("panel", "") or "conditions" for b in bases]
    figure = os.path.join(dest, "fig2c_learning_curves.png")
    plot_learning_curves(bases, panels, None, figure, rows=grid_rows)
    from PIL import Image  # a 64-colour palette: a quarter of the bytes, the same picture

    Image.open(figure).convert("RGB").quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(figure, optimize=True)
    return {n: cond[n]["final_success_mean"] for n in new}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir")
    p.add_argument("dest")
    p.add_argument("--tags", nargs="*", default=None)
    p.add_argument("--out-table")
    a = p.parse_args(argv)
    rows, summary = read(a.run_dir)
    groups = {}
    for name in summary["conditions"]:
        parts = split_name(name, a.tags)
        if parts is None:
            continue
        base, rule, tag = parts
        groups.setdefault(tag, {})[name] = f"{base}@{rule}"
    lines = []
    for tag, names in groups.items():
        dest = a.dest if tag is None else os.path.join(a.dest, tag)
        stats = file_setting(rows, summary, names, dest, os.path.basename(os.path.normpath(a.run_dir)))
        bases = list(dict.fromkeys(n.partition("@")[0] for n in stats))
        rules = list(dict.fromkeys(n.partition("@")[2] for n in stats))
        if not lines:
            lines = ["| setting | rule | " + " | ".join(SHORT.get(b, b) for b in bases) + " |",
                     "|---|---|" + "---|" * len(bases)]
        for rule in rules:
            lines.append(f"| {tag or os.path.basename(os.path.normpath(a.dest))} | {rule} | " +
                         " | ".join(f"{100 * stats[f'{b}@{rule}']:.1f}" for b in bases) + " |")
    table = "\n".join(lines) + "\n"
    print(table)
    if a.out_table:
        with open(a.out_table, "w") as f:
            f.write(table)


if __name__ == "__main__":
    main()
