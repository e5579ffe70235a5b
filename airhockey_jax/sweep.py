"""Hydra entry point: `python -m airhockey_jax.sweep +experiment=<name> [overrides]`.

Runs every condition x reservoir seed of the experiment as one jitted, vmapped program, in
chunks of episodes: a progress line per chunk, an orbax checkpoint after each, and resume from
the last checkpoint when rerun with the same output directory (a resumed run gives the same
results as an uninterrupted one). Writes, atomically, into the run directory: `config.yaml`,
`episodes.csv` (condition, seed, episode, success, return, length), `summary.json` and the
Fig. 2 figures. A physics blow-up (NaN) stops the run with where it happened; nothing of that
chunk is written.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import io
import json
import logging
import os
import shutil
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from jax.sharding import Mesh, NamedSharding

with contextlib.redirect_stdout(io.StringIO()):  # MJX prints a line for each optional backend not installed (warp-lang)
    import mujoco.mjx  # noqa: F401
from jax.sharding import PartitionSpec as P

from airhockey_jax import results, rundir
from airhockey_jax.config import ConfigError
from airhockey_jax.experiment import RunConfig, build_run_config, compose, conditions_pytree, readout_of, to_dict
from airhockey_jax.train import make_train


class PhysicsError(RuntimeError):
    """The simulation produced non-finite values."""


class LearningError(RuntimeError):
    """The learned state (readout weights) became non-finite."""


def _fmt(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


def seed_keys(run: RunConfig):
    return jax.vmap(lambda s: jax.random.fold_in(jax.random.key(run.seed), s))(jnp.arange(run.n_seeds))


class Runner:
    """The compiled, lane-batched pieces of one run.

    Lanes are conditions x seeds flattened (lane c * n_seeds + s) and vmapped once; with several
    devices the lane axis is sharded over a 1-D mesh (`NamedSharding`) and the training chunk is
    a `shard_map` over it, so each device runs its share of the lanes independently.
    On one device the chunk is the plain vmapped program.
    """

    def __init__(self, run: RunConfig):
        self.run = run
        self.fns = make_train(run.train_config())
        C, S = len(run.conditions), run.n_seeds
        self.n_lanes = C * S
        devices = jax.devices() if run.n_devices == 0 else jax.devices()[: run.n_devices]
        if run.n_devices > len(jax.devices()):
            raise ConfigError(f"n_devices={run.n_devices} but only {len(jax.devices())} device(s) are visible")
        if self.n_lanes % len(devices):
            raise ConfigError(f"{C} condition(s) x {S} seed(s) = {self.n_lanes} lanes do not divide over "
                              f"{len(devices)} devices; change n_seeds or set n_devices")
        self.mesh = Mesh(np.array(devices), ("lanes",))
        lanes = NamedSharding(self.mesh, P("lanes"))
        place = lambda tree: jax.device_put(tree, lanes)
        conds = conditions_pytree(run)
        self.conditions = place(jax.tree.map(lambda x: jnp.repeat(x, S, axis=0), conds))
        self.keys = place(jnp.tile(jax.random.key_data(seed_keys(run)), (C, 1)))
        trials = run.agent.readout.trials_per_update
        self.updates_per_chunk = run.chunk_episodes // trials
        # the programs are named functions, so JAX's compile logs and profiles name them
        def init_lane(key_data, cond):
            return self.fns.init(jax.random.wrap_key_data(key_data), cond)

        def train_chunk(state, cond):
            return self.fns.run(state, cond, self.updates_per_chunk)

        # the state is placed as the chunk returns it, so the second chunk reuses the first's program
        self.init = jax.jit(jax.vmap(init_lane), out_shardings=lanes)
        # several devices: a shard_map, so each device runs the loop over its own lanes with no
        # collective inside it (the lanes are independent; under plain jit the auto-reset
        # while_loop's predicate and its per-lane metric writes would be cross-device operations
        # at every control step). One device: the plain vmapped program.
        chunk = jax.vmap(train_chunk)
        if len(devices) > 1:
            chunk = jax.shard_map(chunk, mesh=self.mesh, in_specs=(P("lanes"), P("lanes")), out_specs=P("lanes"),
                                  check_vma=False)
        self.run_chunk = jax.jit(chunk, donate_argnums=0)

        def evaluate(state, cond, key):
            keys = jax.random.split(key, run.eval_episodes)
            summ, _, traj = jax.vmap(self.fns.episode, (None, None, None, 0))(state.weights, state.reservoir, cond, keys)
            return summ, {k: traj[k] for k in ("p_forward", "distance_m", "valid", "action", "success")}

        # any subset of lanes (state and conditions picked alike) gets the same evaluation keys; the
        # key is an argument, not a constant, so runs that differ only in seed share the program
        self.eval_key = jax.random.fold_in(jax.random.key(run.seed), 10_000_019)

        def evaluate_keyed(state, cond, key):
            return jax.vmap(evaluate, (0, 0, None))(state, cond, key)

        self.evaluate_keyed = jax.jit(evaluate_keyed)
        self.evaluate_lanes = lambda st, cond: self.evaluate_keyed(st, cond, self.eval_key)
        self.evaluate = lambda st: self.evaluate_lanes(st, self.conditions)

        def weights_finite(state):
            return jnp.isfinite(state.weights).all(axis=(-2, -1))

        self.weights_finite = jax.jit(weights_finite)  # (lanes,) bool

    def grid(self, tree, n_conditions=None):
        """Host copy with the lane axis split into (condition, seed); `n_conditions` for a subset
        of whole conditions' lanes (default: all of the run's)."""
        C, S = n_conditions or len(self.run.conditions), self.run.n_seeds
        return jax.tree.map(lambda x: np.asarray(x).reshape(C, S, *np.shape(x)[1:]), _fetch(tree))


def _fetch(tree):
    """Device -> host; across processes (multi-host runs) via an all-gather."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.device_get(tree)


def estimated_bytes_per_device(run: RunConfig) -> int:
    """A lower bound of the device memory the training chunk holds live, per device: each lane's
    input synapses (N x 60) and, per trial, its e-prop carry (3 arrays of N x 2) twice (the
    auto-reset loop computes the next update's state beside the current one) and one control
    window's input currents (T x N), in float32. XLA's temporaries come on top."""
    n = run.agent.reservoir.n_neurons
    k = run.agent.readout.trials_per_update
    window = int(round(run.env.control_dt_s * 1000.0 / run.agent.reservoir.dt_ms))
    per_lane = 4 * (n * 6 * run.agent.encoder.n_per_variable + k * (2 * 6 * n + window * n))
    n_devices = run.n_devices or jax.device_count()
    return per_lane * -(-len(run.conditions) * run.n_seeds // n_devices)


def device_memory_bytes() -> int | None:
    """Memory of the first device (a GPU's allocator limit; the host's RAM for the CPU)."""
    stats = jax.devices()[0].memory_stats() or {}
    if "bytes_limit" in stats:
        return int(stats["bytes_limit"])
    if jax.devices()[0].platform == "cpu":
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return None


def check_memory(run: RunConfig) -> None:
    """Refuse, before compiling, a run whose lanes cannot fit the device's memory."""
    need, have = estimated_bytes_per_device(run), device_memory_bytes()
    if have is not None and need > have:
        lanes = len(run.conditions) * run.n_seeds
        raise ConfigError(f"{lanes} lanes of {run.agent.reservoir.n_neurons} neurons need at least "
                          f"{need / 2**30:.1f} GiB per device, more than its {have / 2**30:.1f} GiB; "
                          "run fewer seeds or conditions, or spread them over more devices")


def execute(run: RunConfig, out_dir: str, log=print, runner: Runner | None = None) -> dict:
    """Run (or resume, or extend) the experiment into out_dir; returns the summary dict.

    `runner` reuses the compiled program of an earlier call with the same `run`. Before anything
    compiles, the directory is locked and checked (`rundir`): another configuration's run is
    refused, a complete run is reported as it is. Checkpoints are keyed by episodes done.
    """
    lead = jax.process_index() == 0  # in multi-host runs one process writes the files
    fingerprint = rundir.result_config(to_dict(run))
    check_memory(run)
    try:
        os.makedirs(out_dir, exist_ok=True)
        lock = rundir.Lock(out_dir).acquire() if lead else None
    except OSError as e:
        raise ConfigError(f"cannot write the output directory {out_dir}: {e.strerror or e}") from None
    try:
        prior = rundir.inspect(out_dir, fingerprint, run.n_episodes, run.chunk_episodes)
        if prior.complete:
            log(f"{out_dir} already holds this run, complete; nothing to do (its results: summary.json)")
            with open(os.path.join(out_dir, "summary.json")) as f:
                return json.load(f)
        if lead:  # the fingerprint first: every later file is this configuration's
            lock.claim()
            rundir.begin(out_dir, fingerprint)
        with open(os.path.join(out_dir, "sweep.log"), "a") if lead else open(os.devnull, "w") as logfile:
            def say(line: str) -> None:
                logfile.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
                logfile.flush()
                log(line)

            return _execute(run, out_dir, say, runner or Runner(run), prior, lead)
    finally:
        if lock is not None:
            lock.release()


def _execute(run: RunConfig, out_dir: str, log, runner: Runner, prior: rundir.Prior, lead: bool) -> dict:
    import orbax.checkpoint as ocp

    assert runner.run == run
    C, S = len(run.conditions), run.n_seeds
    trials = run.agent.readout.trials_per_update
    metrics = empty_metrics(run)

    t0 = time.time()
    state = runner.init(runner.keys, runner.conditions)
    # the training chunk compiles on a helper thread while the evaluation compiles and runs here:
    # XLA's compile releases the GIL, so the two compiles overlap, and the chunk's jit reuses it
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        chunk_compiled = pool.submit(lambda: runner.run_chunk.lower(state, runner.conditions).compile())
        before = runner.grid(runner.evaluate(state))  # the untrained agent (init is deterministic)
        chunk_compiled.result()
    startup_s = time.time() - t0  # compiling (or loading from the cache) and the first evaluation
    log(f"programs compiled and the untrained agent evaluated in {startup_s:.1f} s")
    ckpt_dir = os.path.abspath(os.path.join(out_dir, rundir.CHECKPOINTS))
    # synchronous saves: a checkpoint announced by the progress line is on disk
    options = ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False)
    manager = ocp.CheckpointManager(ckpt_dir, options=options)
    done, wall_before = 0, 0.0
    if prior.episodes_done:
        done, state, metrics, wall_before = restore_latest(manager, out_dir, state, run, log)
        if (run.n_episodes - done) % run.chunk_episodes:
            raise ConfigError(f"{out_dir}: the readable checkpoint is after {done} episodes; resume with a "
                              f"chunk_episodes that divides the remaining {run.n_episodes - done}")
        extended = f"; extending the run of {prior.run_episodes} to {run.n_episodes} episodes" \
            if prior.run_episodes < run.n_episodes else ""
        log(f"resumed from the checkpoint after {done} episodes{extended}")
    if lead:  # only now: a refused rerun must not overwrite the config of the run it would mix with
        results.atomic_write(os.path.join(out_dir, "config.yaml"), yaml.safe_dump(to_dict(run), sort_keys=False))

    t_run = time.time()
    chunks_left = (run.n_episodes - done) // run.chunk_episodes
    for i in range(chunks_left):
        state, m = runner.run_chunk(state, runner.conditions)
        m = runner.grid(m)  # (C, S, updates, trials)
        nan = np.asarray(m["nan_step"]) >= 0
        if nan.any():
            c, s, u, k = np.argwhere(nan)[0]
            raise PhysicsError(
                f"non-finite physics state in condition {run.conditions[c].name!r}, seed {s}, episode "
                f"{done + u * trials + k}, control step {int(m['nan_step'][c, s, u, k])}; nothing of this chunk "
                f"was written (the last checkpoint is after {done} episodes)")
        finite = runner.grid(runner.weights_finite(state))  # (C, S)
        if not finite.all():
            c, s = np.argwhere(~finite)[0]
            raise LearningError(
                f"the readout weights became non-finite in condition {run.conditions[c].name!r}, seed {s}, "
                f"within episodes {done}-{done + run.chunk_episodes - 1} (learning rate too large?); nothing of "
                f"this chunk was written (the last checkpoint is after {done} episodes)")
        sl = slice(done, done + run.chunk_episodes)
        for k in metrics:
            metrics[k][:, :, sl] = np.asarray(m[k]).reshape(C, S, -1)
        done += run.chunk_episodes
        wall_s = wall_before + time.time() - t0
        manager.save(done, args=ocp.args.StandardSave(
            {"state": _to_saveable(state, run), "metrics": {k: v[:, :, :done] for k, v in metrics.items()},
             "wall_s": np.float64(wall_s)}))
        rate = (time.time() - t_run) / (i + 1)
        log(f"[{done:>6}/{run.n_episodes} episodes] success {metrics['success'][:, :, sl].mean():.2f} "
            f"(last chunk, all lanes) | elapsed {_fmt(wall_s)} | remaining ~{_fmt(rate * (chunks_left - i - 1))}")
    manager.wait_until_finished()
    manager.close()

    after = runner.grid(runner.evaluate(state))
    wall_s = wall_before + time.time() - t0
    summary = results.write_all(run, out_dir, metrics, before, after, wall_s=wall_s, write=lead,
                                extra={"startup_s": round(startup_s, 2)})
    for name, c in summary["conditions"].items():
        ev = summary["evaluation"][name]
        log(f"{name}: final success {c['final_success_mean']:.3f} (IQR {c['final_success_iqr'][0]:.2f}-"
            f"{c['final_success_iqr'][1]:.2f}), episodes to 90 %: {c['episodes_to_90pct']}, to 95 %: "
            f"{c['episodes_to_95pct']}; evaluation {ev['success_before']:.2f} -> {ev['success_after']:.2f}")
    if lead:
        rundir.finish(out_dir, {"finished": time.strftime("%Y-%m-%d %H:%M:%S"), "episodes": run.n_episodes,
                                "wall_s": summary["wall_s"]})
    log(f"complete: results in {out_dir}")
    return summary


def empty_metrics(run: RunConfig, n_episodes: int | None = None) -> dict:
    """The per-episode table, (conditions, seeds, episodes) per column, before any episode."""
    shape = (len(run.conditions), run.n_seeds, run.n_episodes if n_episodes is None else n_episodes)
    return {k: np.zeros(shape, dt) for k, dt in (("success", bool), ("ret", np.float32), ("length", np.int32))}


def restore_checkpoint(manager, episodes: int, fresh, run: RunConfig):
    """(state, metrics (C, S, run.n_episodes) filled up to `episodes`, wall seconds so far) of the
    checkpoint after `episodes` episodes; `fresh` is the state `init` gives for `run`. Raises
    ValueError if the checkpoint's update count disagrees with its step."""
    import orbax.checkpoint as ocp

    target = {"state": _to_saveable(fresh, run), "metrics": empty_metrics(run, episodes), "wall_s": np.float64(0)}
    restored = manager.restore(episodes, args=ocp.args.StandardRestore(target))
    state = _from_saveable(restored["state"], fresh)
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


def _to_saveable(state, run: RunConfig) -> dict:
    """What a checkpoint holds: the learned part of the state. The reservoirs (input synapses
    and mismatch, most of the bytes) are a pure function of the seed and are redrawn by `init`.
    The reward baseline is learned state only when a condition uses it (baseline_rate > 0)."""
    saved = {"weights": state.weights, "opt_state": state.opt_state, "key": jax.random.key_data(state.key),
             "updates_done": state.updates_done}
    if any(readout_of(run, c).baseline_rate > 0 for c in run.conditions):
        saved["baseline"] = state.baseline
    return saved


def _from_saveable(saved: dict, fresh):
    """`fresh`: the state `init` gives for the same run (it supplies the reservoirs)."""
    return fresh.replace(weights=saved["weights"], opt_state=saved["opt_state"], updates_done=saved["updates_done"],
                         key=jax.random.wrap_key_data(jnp.asarray(saved["key"])),
                         baseline=saved.get("baseline", fresh.baseline))


def use_compilation_cache(run: RunConfig) -> None:
    """Turn on JAX's persistent compilation cache at `run.compilation_cache_dir` (None: leave it
    off), so a rerun or a run of the same shapes skips compiling. A process-wide JAX setting:
    only the command-line entry points call it."""
    if run.compilation_cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.abspath(os.path.expanduser(run.compilation_cache_dir)))


USAGE = """usage: python -m airhockey_jax.sweep [+experiment=NAME] [KEY=VALUE ...]

Runs an experiment (conf/experiment/NAME.yaml) with Hydra overrides of conf/config.yaml, into
hydra.run.dir (default outputs/<name>); rerun the same command to resume an interrupted run."""


def _quiet() -> None:
    """Silence the libraries' start-up chatter (JAX's platform probes, orbax's per-save lines)."""
    for name in ("absl", "jax._src.xla_bridge", "jax._src.compiler", "orbax"):
        logging.getLogger(name).setLevel(logging.ERROR)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    os.environ.setdefault("GRPC_VERBOSITY", "ERROR")


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(USAGE)
        return
    flags = [a for a in argv if a.startswith("-")]
    if flags:
        print(f"configuration error: unknown option(s) {flags}; only KEY=VALUE overrides are taken\n{USAGE}",
              file=sys.stderr)
        sys.exit(2)
    _quiet()
    try:
        data, out_dir = compose(argv)
        run = build_run_config(data)
    except ConfigError as e:
        print(f"configuration error: {e}", file=sys.stderr)
        sys.exit(2)
    if run.distributed.enabled:
        d = run.distributed
        jax.distributed.initialize(coordinator_address=d.coordinator_address, num_processes=d.num_processes,
                                   process_id=d.process_id)
    use_compilation_cache(run)
    print(f"airhockey_jax: {run.name}: {len(run.conditions)} condition(s) x {run.n_seeds} seed(s) x "
          f"{run.n_episodes} episodes, {run.agent.reservoir.n_neurons} neurons, {run.env.mjx_impl} physics, on "
          f"{jax.device_count()} {jax.devices()[0].platform} device(s); writing to {out_dir}", flush=True)
    try:
        execute(run, out_dir, log=lambda s: print(s, flush=True))
    except (ConfigError, PhysicsError, LearningError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        steps = rundir.checkpoint_steps(out_dir)
        kept = f"its last checkpoint is after {steps[0]} episodes" if steps else "no checkpoint was written yet"
        print(f"\ninterrupted: {out_dir} keeps what finished ({kept}); rerun the same command to resume",
              file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    main()
