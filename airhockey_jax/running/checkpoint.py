"""What a run's checkpoint holds and how it is restored: the learned state (readout weights,
optimiser state, key, update count, the reward baseline where used) and the per-episode table so
far, keyed by episodes done (orbax, one step per chunk)."""

from __future__ import annotations

import os
import shutil

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.config import ConfigError, RunConfig, readout_of
from airhockey_jax.running import rundir


def empty_metrics(run: RunConfig, n_episodes: int | None = None) -> dict:
    """The per-episode table, (conditions, seeds, episodes) per column, before any episode."""
    shape = (len(run.conditions), run.n_seeds, run.n_episodes if n_episodes is None else n_episodes)
    return {k: np.zeros(shape, dt) for k, dt in (("success", bool), ("ret", np.float32), ("length", np.int32))}


def restore_checkpoint(manager, episodes: int, fresh, run: RunConfig):
    """(state, metrics (C, S, run.n_episodes) filled up to `episodes`, wall seconds so far) of the
    checkpoint after `episodes` episodes; `fresh` is the state `init` gives for `run`. Raises
    ValueError if the checkpoint's update count disagrees with its step."""
    import orbax.checkpoint as ocp

    target = {"state": to_saveable(fresh, run), "metrics": empty_metrics(run, episodes), "wall_s": np.float64(0)}
    restored = manager.restore(episodes, args=ocp.args.StandardRestore(target))
    state = from_saveable(restored["state"], fresh)
    updates = np.asarray(jax.device_get(state.updates_done))
    if not (updates * run.agent.readout.trials_per_update == episodes).all():
        raise ValueError(f"its update counts ({updates.min()}-{updates.max()}) do not match {episodes} episodes")
    metrics = empty_metrics(run)
    for k, v in restored["metrics"].items():
        metrics[k][:, :, :episodes] = np.asarray(v)
    return state, metrics, float(restored["wall_s"])


def restore_latest(manager, out_dir: str, fresh, run: RunConfig, log):
    """(episodes, state, metrics, wall seconds) of the newest readable checkpoint. An unreadable
    one is moved to `checkpoints_unreadable/` with a warning and the previous one is tried."""
    for episodes in rundir.checkpoint_steps(out_dir):
        try:
            return (episodes, *restore_checkpoint(manager, episodes, fresh, run))
        except Exception as e:  # orbax raises many types for a damaged checkpoint
            reason = str(e).strip().splitlines()[0][:160] if str(e).strip() else type(e).__name__
            bad = os.path.join(out_dir, "checkpoints_unreadable", str(episodes))
            os.makedirs(os.path.dirname(bad), exist_ok=True)
            shutil.rmtree(bad, ignore_errors=True)
            os.replace(os.path.join(out_dir, rundir.CHECKPOINTS, str(episodes)), bad)
            manager.reload()
            log(f"warning: the checkpoint after {episodes} episodes is unreadable ({reason}); moved to {bad}, "
                "trying the previous one")
    raise ConfigError(f"{out_dir}: no readable checkpoint is left (unreadable ones are in "
                      "checkpoints_unreadable/); delete the directory to start the run anew")


def to_saveable(state, run: RunConfig) -> dict:
    """What a checkpoint holds: the learned part of the state. The reservoirs (input synapses
    and mismatch, most of the bytes) are a pure function of the seed and are redrawn by `init`.
    The reward baseline is learned state only when a condition uses it (baseline_rate > 0)."""
    saved = {"weights": state.weights, "opt_state": state.opt_state, "key": jax.random.key_data(state.key),
             "updates_done": state.updates_done}
    if any(readout_of(run.agent.readout, c).baseline_rate > 0 for c in run.conditions):
        saved["baseline"] = state.baseline
    return saved


def from_saveable(saved: dict, fresh):
    """`fresh`: the state `init` gives for the same run (it supplies the reservoirs)."""
    return fresh.replace(weights=saved["weights"], opt_state=saved["opt_state"], updates_done=saved["updates_done"],
                         key=jax.random.wrap_key_data(jnp.asarray(saved["key"])),
                         baseline=saved.get("baseline", fresh.baseline))
