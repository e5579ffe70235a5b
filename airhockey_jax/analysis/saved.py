"""A finished run read back from its directory: its configuration (from `fingerprint.json`, no
compile), its trained and initial lanes, and one lane's evaluation episodes. Every analysis
command (report, viz, export) reads a run through these."""

from __future__ import annotations

import os
import sys

import jax
import numpy as np

from airhockey_jax.config import ConfigError
from airhockey_jax.running import rundir
from airhockey_jax.running.experiment import build_run_config


def read_run(run_dir: str):
    """The RunConfig of the run in run_dir, from its fingerprint (`rundir.run_config`), without
    compiling anything: for checking an analysis command's arguments before the run loads."""
    return build_run_config(rundir.run_config(run_dir, warn=lambda line: print(line, file=sys.stderr)))


def check_finished(run_dir: str, run) -> list:
    """The run's checkpoint steps (newest first); ConfigError unless its last chunk is checkpointed."""
    steps = rundir.checkpoint_steps(run_dir)
    if not steps and os.path.exists(os.path.join(run_dir, rundir.COMPLETE)):
        raise ConfigError(f"{run_dir}: the run is complete but its checkpoints are gone ({rundir.CHECKPOINTS}/ deleted "
                          "or moved); its result files remain, but report, viz and export read the last checkpoint: "
                          "rerun its sweep command into a new directory (hydra.run.dir=...) to have one")
    if not steps or steps[0] != run.n_episodes:
        done = f"{steps[0]} of {run.n_episodes} episodes" if steps else f"none of {run.n_episodes} episodes"
        raise ConfigError(f"{run_dir}: the run has not finished ({done} checkpointed); rerun its sweep command "
                          "to finish it, then report")
    return steps


def load_run(run_dir: str, compilation_cache: bool = False, run=None):
    """(RunConfig, Runner, initial and final TrainState of every lane, metrics (C, S, E)) of a
    finished run; `compilation_cache`: use the run's persistent compilation cache and partitioner (CLI only);
    `run`: its `read_run`, where the caller has it."""
    import orbax.checkpoint as ocp

    from airhockey_jax.running.checkpoint import restore_checkpoint
    from airhockey_jax.running.runner import Runner, use_compilation_cache, use_partitioner

    run = read_run(run_dir) if run is None else run
    steps = check_finished(run_dir, run)
    if compilation_cache:
        use_compilation_cache(run)
        use_partitioner(run)
    runner = Runner(run)
    fresh = runner.init(runner.keys, runner.conditions)
    manager = ocp.CheckpointManager(os.path.abspath(os.path.join(run_dir, rundir.CHECKPOINTS)))
    state, metrics, _ = restore_checkpoint(manager, steps[0], fresh, run)
    return run, runner, fresh, state, metrics


def lane_of(run, condition: str | None, seed: int | None) -> tuple[int, str, int]:
    """(lane, condition name, seed index) of a run's agent; a clear error for an unknown one."""
    names = [c.name for c in run.conditions]
    condition = names[0] if condition is None else condition
    seed = 0 if seed is None else seed
    if condition not in names:
        raise ConfigError(f"the run has no condition {condition!r}; it has {names}")
    if not 0 <= seed < run.n_seeds:
        raise ConfigError(f"seed must be in 0..{run.n_seeds - 1} (the run's n_seeds is {run.n_seeds}), got {seed}")
    return names.index(condition) * run.n_seeds + seed, condition, seed


def lane_trajectory(run_dir: str, condition=None, seed=None, untrained: bool = False, compilation_cache: bool = False,
                    run=None):
    """(run, condition name, seed index, evaluation summary, trajectory) of one lane of a finished
    run: the run's own evaluation episodes (its keys), with the trained or the initial weights;
    trajectory fields are (episodes, control steps, ...) host arrays; `run`: the run's
    `read_run`, where the caller has it."""
    run = read_run(run_dir) if run is None else run
    lane, name, seed = lane_of(run, condition, seed)  # before anything loads or compiles
    run, runner, fresh, state, _ = load_run(run_dir, compilation_cache, run)
    st = fresh if untrained else state
    one = lambda tree: jax.tree.map(lambda x: x[lane:lane + 1], tree)
    summ, traj = runner.evaluate_agents(one(st.weights), one(st.reservoir), one(runner.conditions), runner.eval_key)
    return run, name, seed, jax.tree.map(lambda x: np.asarray(x)[0], summ), jax.tree.map(lambda x: np.asarray(x)[0], traj)
