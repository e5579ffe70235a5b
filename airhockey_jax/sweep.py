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
import errno
import json
import logging
import os
import signal
import sys
import time

import jax
import numpy as np
import yaml

from airhockey_jax.analysis import results
from airhockey_jax.config import ConfigError, RunConfig, to_dict
from airhockey_jax.running import rundir
from airhockey_jax.running.checkpoint import empty_metrics, restore_latest, to_saveable
from airhockey_jax.running.experiment import build_run_config, compose
from airhockey_jax.running.logger import NullLogger, chunk_scalars, make_logger
from airhockey_jax.running.runner import (
    LearningError,
    PhysicsError,
    Runner,
    check_memory,
    layout,
    quiet_libraries,
    use_compilation_cache,
    use_cpu_devices,
    use_partitioner,
)


def _fmt(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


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
        if os.path.isdir(out_dir):  # a read-only copy of a complete run is still complete
            with contextlib.suppress(ConfigError):
                if rundir.inspect(out_dir, fingerprint, run.n_episodes, run.chunk_episodes,
                                  run.agent.readout.trials_per_update).complete:
                    return _complete(out_dir, log, " (read-only)")
        if os.path.islink(out_dir) and not os.path.exists(out_dir):
            raise ConfigError(f"the output directory {out_dir} is a symbolic link to {os.readlink(out_dir)}, which "
                              "does not exist; create its target or choose another directory") from None
        raise ConfigError(f"cannot write the output directory {out_dir}: {e.strerror or e}") from None
    try:
        prior = rundir.inspect(out_dir, fingerprint, run.n_episodes, run.chunk_episodes,
                               run.agent.readout.trials_per_update)
        if prior.complete:
            return _complete(out_dir, log)
        if lead:  # the fingerprint first: every later file is this configuration's
            lock.claim()
            rundir.begin(out_dir, fingerprint)
        with open(os.path.join(out_dir, "sweep.log"), "a") if lead else open(os.devnull, "w") as logfile:
            def say(line: str) -> None:
                logfile.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
                logfile.flush()
                log(line)

            live = make_logger(run, out_dir) if lead else NullLogger(run, out_dir)  # before anything compiles
            try:
                with _library_logs_to(logfile):
                    return _execute(run, out_dir, say, runner or Runner(run), prior, lead, live)
            except (ConfigError, PhysicsError, LearningError, OSError) as e:  # the run's log keeps why it stopped
                _note(logfile, f"error: {e}")
                raise
            except KeyboardInterrupt:
                _note(logfile, "interrupted")
                raise
            finally:
                live.close()
    finally:
        if lock is not None:
            lock.release()


def _complete(out_dir: str, log, how: str = "") -> dict:
    """Report a complete run in out_dir and return its summary, without compiling."""
    log(f"{out_dir} already holds this run, complete{how}; nothing to do (its results: summary.json)")
    if not rundir.checkpoint_steps(out_dir):
        log(f"note: its checkpoints are gone ({rundir.CHECKPOINTS}/), so report, viz and export cannot read it; rerun "
            "into a new directory (hydra.run.dir=...) to have them")
    with open(os.path.join(out_dir, "summary.json")) as f:
        return json.load(f)


LIBRARY_LOGGERS = ("absl", "orbax")  # orbax logs its failures (a full disk: a traceback per file) through absl


@contextlib.contextmanager
def _library_logs_to(logfile):
    """While a run runs, the libraries' log records (orbax's tracebacks among them) go to its
    sweep.log, not to the terminal, where the run's own one-line error stands."""
    handler = logging.StreamHandler(logfile)
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    saved = []
    for name in LIBRARY_LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.propagate, list(logger.handlers)))
        logger.handlers, logger.propagate = [handler], False
    try:
        yield
    finally:
        for logger, propagate, handlers in saved:
            logger.handlers, logger.propagate = handlers, propagate


def _note(logfile, line: str) -> None:
    """Append a line to the run's log, unless the disk refuses it too."""
    try:
        logfile.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
        logfile.flush()
    except OSError:
        pass


def _execute(run: RunConfig, out_dir: str, log, runner: Runner, prior: rundir.Prior, lead: bool, live) -> dict:
    import orbax.checkpoint as ocp

    assert runner.run == run
    metrics = empty_metrics(run)
    if prior.damaged:
        log(f"{', '.join(prior.damaged)} in {out_dir} do not match the run (truncated or damaged); rebuilding the "
            "results from the last checkpoint")

    t0 = time.time()
    # the chunk (training and evaluation: one program) compiles on a helper thread, from the
    # state's shapes and shardings, while the initial state compiles and runs here: XLA's compile
    # releases the GIL, so the two compiles overlap, and the chunk's jit reuses the program
    state_shapes = jax.eval_shape(runner.init, runner.keys, runner.conditions)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        chunk_compiled = pool.submit(lambda: runner.chunk.lower(state_shapes, runner.conditions, runner.eval_key,
                                                                runner.training).compile())
        state = runner.init(runner.keys, runner.conditions)
        chunk_compiled.result()
    state, before = runner.evaluate(state)  # the untrained agent (init is deterministic)
    before = runner.grid(before)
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
            raise ConfigError(f"{out_dir}: the readable checkpoint is after {done} episodes; "
                              + rundir.resume_advice(run.n_episodes, done, run.agent.readout.trials_per_update))
        extended = f"; extending the run of {prior.run_episodes} to {run.n_episodes} episodes" \
            if prior.run_episodes < run.n_episodes else ""
        log(f"resumed from the checkpoint after {done} episodes{extended}")
    if lead:  # only now: a refused rerun must not overwrite the config of the run it would mix with
        rundir.atomic_write(os.path.join(out_dir, "config.yaml"), yaml.safe_dump(to_dict(run), sort_keys=False))

    t_run = time.time()
    chunks_left = (run.n_episodes - done) // run.chunk_episodes
    live.text("physics_backend", run.env.mjx_impl)
    for i in range(chunks_left):
        state, done = _chunk(run, runner, manager, state, metrics, done, i, chunks_left, t0, t_run, wall_before, log,
                             live)
    manager.wait_until_finished()
    manager.close()

    state, after = runner.evaluate(state)
    after = runner.grid(after)
    wall_s = wall_before + time.time() - t0
    summary = results.write_all(layout(run), out_dir, metrics, before, after, wall_s=wall_s, write=lead,
                                extra={"startup_s": round(startup_s, 2),
                                       # wall_s counts every process of the run (resumes, extensions):
                                       # the earlier ones' share, so that it is never read as this one's
                                       "wall_s_earlier_processes": round(float(wall_before), 2)})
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


def _chunk(run, runner, manager, state, metrics, done, i, chunks_left, t0, t_run, wall_before, log, live):
    """Chunk i of the run: train, check, record into `metrics`, checkpoint, report. (state, episodes done)."""
    import orbax.checkpoint as ocp

    C, S = len(run.conditions), run.n_seeds
    trials = run.agent.readout.trials_per_update
    t_chunk = time.time()
    weights_before = runner.grid(state.weights) if live.active else None  # before the chunk donates the state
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
    per_episode = {k: np.asarray(v).reshape(C, S, -1) for k, v in m.items()}  # (C, S, chunk episodes)
    sl = slice(done, done + run.chunk_episodes)
    for k in metrics:
        metrics[k][:, :, sl] = per_episode[k]
    done += run.chunk_episodes
    wall_s = wall_before + time.time() - t0
    try:
        manager.save(done, args=ocp.args.StandardSave(
            {"state": to_saveable(state, run), "metrics": {k: v[:, :, :done] for k, v in metrics.items()},
             "wall_s": np.float64(wall_s)}))
    except Exception as e:  # orbax reports a full disk as tensorstore's RESOURCE_EXHAUSTED, not as an OSError
        if "RESOURCE_EXHAUSTED" in str(e) or "No space left" in str(e):
            raise OSError(errno.ENOSPC, "No space left on device (saving the checkpoint after "
                          f"{done} episodes)", manager.directory) from None
        raise
    rate = (time.time() - t_run) / (i + 1)
    log(f"[{done:>6}/{run.n_episodes} episodes] success {metrics['success'][:, :, sl].mean():.2f} "
        f"(last chunk, all lanes) | elapsed {_fmt(wall_s)} | remaining ~{_fmt(rate * (chunks_left - i - 1))}")
    if live.active:
        live.scalars(done, chunk_scalars([c.name for c in run.conditions], per_episode, weights_before,
                                         runner.grid(state.weights), run.chunk_episodes // trials, time.time() - t_chunk))
    return state, done



USAGE = """usage: python -m airhockey_jax.sweep [+experiment=NAME] [KEY=VALUE ...]

Runs an experiment (conf/experiment/NAME.yaml) with Hydra overrides of conf/config.yaml, into
hydra.run.dir (default outputs/<name>); rerun the same command to resume an interrupted run."""



class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: the run keeps what finished and says how to resume."""


def _terminate(signum, frame):
    raise Terminated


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
    quiet_libraries()
    try:
        data, out_dir = compose(argv)
        use_cpu_devices(data.get("cpu_devices"))  # before build_run_config starts JAX's backend
        run = build_run_config(data)
    except ConfigError as e:
        print(f"configuration error: {e}", file=sys.stderr)
        sys.exit(2)
    if run.distributed.enabled:
        d = run.distributed
        jax.distributed.initialize(coordinator_address=d.coordinator_address, num_processes=d.num_processes,
                                   process_id=d.process_id)
    use_compilation_cache(run)
    use_partitioner(run)
    print(f"airhockey_jax: {run.name}: {len(run.conditions)} condition(s) x {run.n_seeds} seed(s) x "
          f"{run.n_episodes} episodes, {run.agent.reservoir.n_neurons} neurons, {run.env.mjx_impl} physics, on "
          f"{jax.device_count()} {jax.devices()[0].platform} device(s); writing to {out_dir}", flush=True)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        execute(run, out_dir, log=lambda s: print(s, flush=True))
    except (ConfigError, PhysicsError, LearningError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except OSError as e:  # a full disk, a read-only or vanished directory, while writing
        steps = rundir.checkpoint_steps(out_dir)
        kept = f"its last checkpoint is after {steps[0]} episodes" if steps else "no checkpoint was written yet"
        print(f"error: cannot write {e.filename or out_dir}: {e.strerror or e}; {out_dir} keeps what finished "
              f"({kept}); free the space or fix the directory and rerun the same command", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt as e:
        steps = rundir.checkpoint_steps(out_dir)
        kept = f"its last checkpoint is after {steps[0]} episodes" if steps else "no checkpoint was written yet"
        print(f"\ninterrupted: {out_dir} keeps what finished ({kept}); rerun the same command to resume",
              file=sys.stderr)
        sys.exit(143 if isinstance(e, Terminated) else 130)
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    main()
