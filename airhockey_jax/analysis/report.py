"""Reproduction report of one experiment from a finished run.

    python -m airhockey_jax.analysis.report RUN_DIR --experiment task_generalization --out experiments/task_generalization

    python -m airhockey_jax.analysis.report RUN_DIR --experiment encoding_range --variant damped --out ...

RUN_DIR is a sweep's output directory (its `config.yaml` and last checkpoint); the experiment's
conditions are those of `conf/experiment/<experiment>.yaml`, looked up by name in the run (the
`paper` experiment runs both of the paper's experiments as one program); with --variant, those
of one readout variant of the run (`<name>@<variant>`, reported under the plain names). Writes into --out,
atomically: `summary.json` and `paper_comparison.md` for those conditions, `episodes.csv.gz`, the
Fig. 2c learning curves, Fig. 2a/b before and after training (the run's own evaluation keys), and
`speed_profile.md`/`.json`: success after training by puck speed, with the policy sampled (as
in training) and greedy (argmax of the readout), on fresh starts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax import catalogue
from airhockey_jax.analysis import results
from airhockey_jax.analysis.saved import check_finished, load_run, read_run
from airhockey_jax.config import ConfigError, readout_of, to_dict
from airhockey_jax.running import rundir
from airhockey_jax.running.experiment import compose


def experiment_conditions(name: str) -> list:
    """Condition names of experiment `name` (conf/experiment/<name>.yaml, with its `defaults`)."""
    data, _ = compose([f"+experiment={name}"])
    return [c["name"] for c in catalogue.expand(list(data["conditions"]))]



def speed_profile(runner, st, cond, n_episodes: int, key):
    """Success after training by initial puck speed, sampled and greedy policy, per lane of the
    lane-stacked state `st` and conditions `cond`."""
    from airhockey_jax.task.env import AirHockeyEnv

    fns, env = runner.fns, AirHockeyEnv(runner.run.env)

    def one(weights, reservoir, condition, greedy):
        keys = jax.random.split(key, n_episodes)
        summ, _, _ = jax.vmap(fns.episode, (None, None, None, 0, None))(weights, reservoir, condition, keys, greedy)
        # the launch speed, drawn as the episode's reset draws it (train.trial_start splits the key)
        _, v = jax.vmap(lambda k: env.sample_puck(jax.random.split(k)[0], condition.task))(keys)
        return summ["success"], jnp.hypot(v[:, 0], v[:, 1])

    f = jax.jit(jax.vmap(one, (0, 0, 0, None)))
    out = {}
    for mode, greedy in (("sampled", False), ("greedy", True)):
        success, speed = jax.device_get(f(st.weights, st.reservoir, cond, jnp.asarray(greedy)))
        out[mode] = (np.asarray(success), np.asarray(speed))
    return out


def write_speed_profile(names, seeds, profile, bins_mps, out_dir):
    rows, lines = [], ["| condition | puck speed (m/s) | episodes | success, sampled policy | success, greedy policy |",
                       "|---|---|---|---|---|"]
    for i, name in enumerate(names):
        sl = slice(i * seeds, (i + 1) * seeds)
        s_succ, speed = profile["sampled"][0][sl].ravel(), profile["sampled"][1][sl].ravel()
        g_succ = profile["greedy"][0][sl].ravel()
        row = {"condition": name, "sampled": float(s_succ.mean()), "greedy": float(g_succ.mean()), "bins": []}
        lines.append(f"| {name} | all | {s_succ.size} | {100 * s_succ.mean():.1f} % | {100 * g_succ.mean():.1f} % |")
        if np.ptp(speed) > 1e-3:
            for lo, hi in zip(bins_mps[:-1], bins_mps[1:]):
                m = (speed >= lo) & (speed < hi)
                if m.sum() == 0:
                    continue
                row["bins"].append({"speed_mps": [lo, hi], "episodes": int(m.sum()),
                                    "sampled": float(s_succ[m].mean()), "greedy": float(g_succ[m].mean())})
                lines.append(f"| | {lo:.1f}-{hi:.1f} | {int(m.sum())} | {100 * s_succ[m].mean():.1f} % | "
                             f"{100 * g_succ[m].mean():.1f} % |")
        rows.append(row)
    rundir.atomic_write(os.path.join(out_dir, "speed_profile.json"), json.dumps(rows, indent=1))
    rundir.atomic_write(os.path.join(out_dir, "speed_profile.md"), "\n".join(lines) + "\n")
    return "\n".join(lines)


def report(run_dir: str, names: list, out_dir: str, name: str, wall_s=None, profile_episodes: int = 32, log=print,
           variant=None, compilation_cache: bool = False):
    """Write the report of conditions `names` of the finished run in run_dir into out_dir.

    `variant`: the run's readout variant to report; its conditions `<name>@<variant>` are
    reported under their plain names (so the paper's figures line up with them).
    `compilation_cache`: use the run's persistent compilation cache (a process-wide JAX setting)."""
    from airhockey_jax.running.runner import layout

    if profile_episodes < 1:
        raise ConfigError(f"profile_episodes must be >= 1, got {profile_episodes}")
    rundir.check_output(out_dir, directory=True)
    run = read_run(run_dir)
    check_finished(run_dir, run)  # before the summary: an unfinished run has none yet
    if wall_s is None:
        try:
            with open(os.path.join(run_dir, "summary.json")) as f:
                wall_s = json.load(f)["wall_s"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ConfigError(f"{run_dir}: summary.json is missing or damaged; rerun the run's sweep command, which "
                              "rebuilds it from the last checkpoint, or give the run's wall time with --wall-s") from None
    run, runner, fresh, state, metrics = load_run(run_dir, compilation_cache, run)
    have = [c.name for c in run.conditions]
    wanted = [f"{n}@{variant}" if variant else n for n in names]
    missing = [n for n in wanted if n not in have]
    if missing:
        raise ConfigError(f"the run in {run_dir} has no condition(s) {missing}; it has {have}")
    os.makedirs(out_dir, exist_ok=True)
    idx = [have.index(n) for n in wanted]
    S = run.n_seeds
    lanes = np.concatenate([np.arange(c * S, (c + 1) * S) for c in idx])
    sub_run = dataclasses.replace(run, name=name, conditions=tuple(
        dataclasses.replace(run.conditions[c], name=n) for c, n in zip(idx, names)))
    pick = lambda tree: jax.tree.map(lambda x: x[np.asarray(idx)], tree)
    lane_pick = lambda tree: jax.tree.map(lambda x: x[lanes], tree)
    conds = lane_pick(runner.conditions)
    # only these lanes, with the run's own evaluation keys
    before, after = (runner.grid(runner.evaluate_lanes(lane_pick(st), conds)[1], len(idx)) for st in (fresh, state))
    rules = {n: to_dict(readout_of(run.agent.readout, run.conditions[c])) for c, n in zip(idx, names)}
    extra = {"run_dir": os.path.normpath(run_dir), "variant": variant, "readout": rules}
    summary = results.write_all(layout(sub_run), out_dir, pick(metrics), before, after, wall_s=wall_s, gzip_episodes=True,
                                extra=extra)
    hi = max(c.speed_max_mps for c in sub_run.conditions)
    bins = np.round(np.arange(0.0, hi + 0.1 + 1e-9, 0.1), 2)
    key = jax.random.fold_in(jax.random.key(run.seed), 20_000_003)  # starts unseen in training and evaluation
    profile = speed_profile(runner, lane_pick(state), conds, profile_episodes, key)
    log(results.paper_table(summary["paper_comparison"]) if summary["paper_comparison"] else "")
    log(write_speed_profile(names, S, profile, bins, out_dir))
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--experiment", help="report the conditions of conf/experiment/<name>.yaml")
    which.add_argument("--conditions", nargs="+", help="report these conditions of the run")
    ap.add_argument("--variant", help="report this readout variant of the run (conditions <name>@<variant>)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--wall-s", type=float, default=None, help="the run's wall time, if it was resumed")
    ap.add_argument("--profile-episodes", type=int, default=32,
                    help="fresh starts for the speed profile (the same starts for every seed)")
    args = ap.parse_args(argv)
    try:
        names = experiment_conditions(args.experiment) if args.experiment else args.conditions
        report(args.run_dir, names, args.out, args.experiment or "report", args.wall_s, args.profile_episodes,
               variant=args.variant, compilation_cache=True)
    except ConfigError as e:
        ap.error(str(e))


if __name__ == "__main__":
    main()
