"""What the baselines share: their results written as the sweep writes its own (`episodes.csv`,
`summary.json`, `fig2c_learning_curves.png`) and their command line (the sweep's overrides, one
error line and exit 2 for bad input or a physics blow-up)."""

from __future__ import annotations

import json
import os
import sys
from typing import Callable

import numpy as np

from airhockey_jax.analysis import results
from airhockey_jax.config import ConfigError, RunConfig
from airhockey_jax.running import rundir
from airhockey_jax.running.runner import PhysicsError, layout, quiet_libraries, use_compilation_cache


def check_finite(blown, run_cfg: RunConfig) -> None:
    """PhysicsError naming the first (condition, seed, episode) where `blown` (C, S, E) is True:
    a blow-up is reported with where it happened, never written as a result."""
    bad = np.argwhere(np.asarray(blown))
    if bad.size:
        c, s, e = bad[0]
        raise PhysicsError(f"physics blow-up (NaN): condition {run_cfg.conditions[c].name!r}, seed {s}, episode {e}; "
                           "nothing was written")


def write_results(run_cfg: RunConfig, out_dir: str, grid: dict, summary: dict, log=print) -> dict:
    """The per-episode table of `grid` (field -> (conditions, seeds, episodes)), the learning
    curves, `summary` with each condition's statistics and the paper comparison added, and that
    comparison as `paper_comparison.md`; one line per condition."""
    names = list(layout(run_cfg).conditions)
    summary = {**summary, "conditions": results.summarize(names, grid["success"])}
    summary["paper_comparison"] = results.paper_comparison(summary["conditions"], grid["success"], names)
    os.makedirs(out_dir, exist_ok=True)
    if summary["paper_comparison"]:
        rundir.atomic_write(os.path.join(out_dir, "paper_comparison.md"), results.paper_table(summary["paper_comparison"]))
    rundir.atomic_write(os.path.join(out_dir, "episodes.csv"), results.episodes_csv(names, grid))
    results.plot_learning_curves(names, list(layout(run_cfg).panels), grid["success"],
                                 os.path.join(out_dir, "fig2c_learning_curves.png"))
    rundir.atomic_write(os.path.join(out_dir, "summary.json"), json.dumps(summary, indent=1))
    for name, c in summary["conditions"].items():
        log(f"{name}: final success {c['final_success_mean']:.3f} (IQR {c['final_success_iqr'][0]:.2f}-"
            f"{c['final_success_iqr'][1]:.2f}), episodes to 90 % {c['episodes_to_90pct']}")
    return summary


def main(argv, suffix: str, banner: Callable[[RunConfig], str], run: Callable[[RunConfig, str], dict]) -> None:
    """A baseline's command: the sweep's overrides to a validated `RunConfig` (default directory
    outputs/<name>_<suffix>, beside, never into, the sweep's own), then `run(run_cfg, out_dir)`."""
    from airhockey_jax.running.experiment import build_run_config, compose

    argv = sys.argv[1:] if argv is None else argv
    try:
        tree, out_dir = compose(argv)
        run_cfg = build_run_config(tree)
        if not any(a.startswith("hydra.run.dir=") for a in argv):
            out_dir += f"_{suffix}"
        rundir.check_output(out_dir, directory=True)
    except ConfigError as e:
        print(f"configuration error: {e}", file=sys.stderr)
        sys.exit(2)
    quiet_libraries()
    use_compilation_cache(run_cfg)  # the sweep's persistent compilation cache (compilation_cache_dir)
    print(f"{banner(run_cfg)}; writing to {out_dir}", flush=True)
    try:
        run(run_cfg, out_dir)
    except (ConfigError, PhysicsError) as e:  # a blow-up names its lane and episode, and writes no result
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
