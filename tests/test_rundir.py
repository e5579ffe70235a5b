"""A run directory never lies: resume with another chunk size, locks, refusals that write
nothing, the fingerprint beside the results, corrupt checkpoints, non-finite learning, records."""

import dataclasses
import json
import math
import os
import pathlib
import time

import jax
import pytest
from tiny import BACKEND_COMPILE, tiny_run

from airhockey_jax import sweep
from airhockey_jax.config import ConfigError, ReadoutConfig
from airhockey_jax.running import rundir
from airhockey_jax.running.runner import LearningError
from airhockey_jax.sweep import execute


class _Interrupt(Exception):
    pass


def _interrupt_after(episodes: int):
    def log(msg):
        if msg.startswith(f"[{episodes:>6}/"):  # printed once that checkpoint is on disk
            raise _Interrupt
    return log


def _snapshot(d: pathlib.Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


class _Compiles:
    """Counts XLA compiles while active."""

    def __enter__(self):
        self.n = 0
        self._fn = lambda event, secs, **kw: setattr(self, "n", self.n + 1) if event == BACKEND_COMPILE else None
        jax.monitoring.register_event_duration_secs_listener(self._fn)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._fn)


def test_resume_with_another_chunk_size_is_exact_or_refused(tmp_path):
    """Checkpoints are keyed by episodes done: a run interrupted after 4 of 12 episodes (chunks
    of 2) resumes with chunks of 4 to exactly the uninterrupted result; chunks of 6, which do
    not divide the remaining 8 episodes, are refused before compiling, and write nothing."""
    run2, run4 = tiny_run(n_episodes=12, chunk_episodes=2), tiny_run(n_episodes=12, chunk_episodes=4)
    ref = execute(run4, str(tmp_path / "ref"), log=lambda s: None)
    out = tmp_path / "b"
    with pytest.raises(_Interrupt):
        execute(run2, str(out), log=_interrupt_after(4))
    assert rundir.checkpoint_steps(str(out)) == [4, 2] and not (out / rundir.COMPLETE).exists()
    before = _snapshot(out)
    # the advice names chunk sizes that divide both the run (12) and the remaining 8 episodes
    with _Compiles() as c, pytest.raises(ConfigError, match=r"after 4 episodes.*chunk_episodes=4 \(or 2\)"):
        execute(dataclasses.replace(run2, chunk_episodes=6), str(out), log=lambda s: None)
    assert c.n == 0 and _snapshot(out) == before
    logs, t0 = [], time.time()
    resumed = execute(run4, str(out), log=logs.append)
    assert "resumed from the checkpoint after 4 episodes" in logs
    assert resumed["wall_s"] > time.time() - t0  # the wall time counts the interrupted process too
    assert 0 < resumed["wall_s_earlier_processes"] < resumed["wall_s"]  # and says how much of it was earlier
    assert resumed["conditions"] == ref["conditions"] and resumed["evaluation"] == ref["evaluation"]
    assert (out / "episodes.csv").read_text() == (tmp_path / "ref" / "episodes.csv").read_text()
    assert json.loads((out / rundir.COMPLETE).read_text())["wall_s"] == resumed["wall_s"]
    log_text = (out / "sweep.log").read_text()
    assert "[     4/12 episodes]" in log_text and "[    12/12 episodes]" in log_text and "complete" in log_text


def test_a_complete_run_is_reported_not_rerun_and_can_be_extended(tmp_path):
    run = tiny_run()
    out = tmp_path / "a"
    execute(run, str(out), log=lambda s: None)
    before = _snapshot(out)
    with _Compiles() as c:
        again = execute(run, str(out), log=lambda s: None)
    assert c.n == 0 and _snapshot(out) == before  # wall_s and startup_s are not overwritten
    assert again == json.loads((out / "summary.json").read_text())
    with pytest.raises(ConfigError, match="only be extended"):
        execute(tiny_run(n_episodes=2), str(out), log=lambda s: None)
    assert _snapshot(out) == before
    # extending 4 -> 8 episodes gives the 8-episode run
    longer = tiny_run(n_episodes=8)
    logs = []
    ext = execute(longer, str(out), log=logs.append)
    assert any("extending the run of 4 to 8 episodes" in line for line in logs)
    full = execute(longer, str(tmp_path / "full"), log=lambda s: None)
    assert ext["conditions"] == full["conditions"]
    assert (out / "episodes.csv").read_text() == (tmp_path / "full" / "episodes.csv").read_text()


def test_a_held_directory_is_refused_naming_its_holder(tmp_path):
    with rundir.Lock(str(tmp_path)) as held:
        held.claim()
        before = _snapshot(tmp_path)
        with pytest.raises(ConfigError, match=rf"in use by pid {os.getpid()} on"):
            execute(tiny_run(), str(tmp_path), log=lambda s: None)
        assert _snapshot(tmp_path) == before
    rundir.Lock(str(tmp_path)).acquire().release()  # released with its holder
    assert (tmp_path / rundir.LOCK).read_text() == ""  # and the holder's name with it


def test_another_configuration_is_refused_before_compiling_even_without_checkpoints(tmp_path):
    run = tiny_run()
    execute(run, str(tmp_path), log=lambda s: None)
    other = dataclasses.replace(run, seed=5, agent=dataclasses.replace(
        run.agent, readout=dataclasses.replace(run.agent.readout, learning_rate=2e-3)))
    before = _snapshot(tmp_path)
    with _Compiles() as c, pytest.raises(ConfigError, match=r"agent\.readout\.learning_rate \(0\.001 -> 0\.002\); "
                                                            r"seed \(0 -> 5\)"):
        execute(other, str(tmp_path), log=lambda s: None)
    assert c.n == 0 and _snapshot(tmp_path) == before
    # the fingerprint lives beside the results: deleting checkpoints/ does not disarm the guard
    import shutil

    shutil.rmtree(tmp_path / "checkpoints")
    with pytest.raises(ConfigError, match="different configuration"):
        execute(other, str(tmp_path), log=lambda s: None)
    # results without a fingerprint are refused as of unknown origin, not as "different"
    (tmp_path / rundir.FINGERPRINT).unlink()
    with pytest.raises(ConfigError, match="no fingerprint.json"):
        execute(run, str(tmp_path), log=lambda s: None)


def test_a_corrupt_latest_checkpoint_falls_back_to_the_previous_one(tmp_path):
    run = tiny_run(n_episodes=6)
    ref = execute(run, str(tmp_path / "ref"), log=lambda s: None)
    out = tmp_path / "b"
    with pytest.raises(_Interrupt):
        execute(run, str(out), log=_interrupt_after(4))
    for f in (out / "checkpoints" / "4").rglob("*"):
        if f.is_file():
            f.write_bytes(b"\0garbage")
    logs = []
    resumed = execute(run, str(out), log=logs.append)
    assert any(line.startswith("warning: the checkpoint after 4 episodes is unreadable") for line in logs)
    assert "resumed from the checkpoint after 2 episodes" in logs
    assert resumed["conditions"] == ref["conditions"]
    assert (out / "episodes.csv").read_text() == (tmp_path / "ref" / "episodes.csv").read_text()
    assert (out / "checkpoints_unreadable" / "4").is_dir()


def test_non_finite_learned_state_stops_the_run(tmp_path):
    run = tiny_run(agent=dataclasses.replace(tiny_run().agent, readout=ReadoutConfig(learning_rate=math.inf)))
    with pytest.raises(LearningError, match=r"readout weights became non-finite in condition '\w+', seed \d"):
        execute(run, str(tmp_path), log=lambda s: None)
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / rundir.COMPLETE).exists()


def test_a_run_too_large_for_memory_is_refused_before_compiling(tmp_path):
    from airhockey_jax.running.runner import MEMORY_SHARE, device_memory_bytes, estimated_bytes_per_device

    with _Compiles() as c, pytest.raises(ConfigError, match="GiB of host memory"):
        execute(tiny_run(n_seeds=10**9), str(tmp_path), log=lambda s: None)
    # a run whose lower bound fits the memory but not its share (the compiler needs the rest)
    per_lane_pair = estimated_bytes_per_device(tiny_run(n_seeds=1))  # two conditions, one seed each
    seeds = int(0.75 * device_memory_bytes() / per_lane_pair)
    assert MEMORY_SHARE * device_memory_bytes() < estimated_bytes_per_device(tiny_run(n_seeds=seeds)) < device_memory_bytes()
    with pytest.raises(ConfigError, match=r"more than 50% of its"):
        execute(tiny_run(n_seeds=seeds), str(tmp_path), log=lambda s: None)
    assert c.n == 0 and not any(tmp_path.iterdir())


def test_the_memory_guard_counts_the_host_memory_the_cpu_devices_share(tmp_path, monkeypatch):
    """Two host devices that each fit half the host's memory do not fit it together."""
    from airhockey_jax.running import runner as runner_lib

    per_lane_pair = runner_lib.estimated_bytes_per_device(tiny_run(n_seeds=1))  # one device here
    seeds = 2 * int(0.375 * runner_lib.device_memory_bytes() / per_lane_pair)  # all lanes: 0.75 of the host
    monkeypatch.setattr(runner_lib, "mesh_size", lambda run, visible: 2)
    per_device = runner_lib.estimated_bytes_per_device(tiny_run(n_seeds=seeds))
    assert per_device < runner_lib.MEMORY_SHARE * runner_lib.device_memory_bytes() < 2 * per_device
    with pytest.raises(ConfigError, match=r"of host memory \(2 CPU device\(s\) sharing it\)"):
        runner_lib.check_memory(tiny_run(n_seeds=seeds))


def test_interrupt_prints_one_line_with_the_way_to_resume(tmp_path, monkeypatch, capsys):
    def interrupted(run, out_dir, log):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "execute", interrupted)
    with pytest.raises(SystemExit) as exit_:
        sweep.main(["+experiment=smoke", f"hydra.run.dir={tmp_path}", "compilation_cache_dir=null"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 130 and len(err) == 1
    assert "no checkpoint was written yet" in err[0] and "rerun the same command to resume" in err[0]


def test_sigterm_is_an_interrupt_with_the_way_to_resume(tmp_path, monkeypatch, capsys):
    import signal

    def terminated(run, out_dir, log):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends

    monkeypatch.setattr(sweep, "execute", terminated)
    with pytest.raises(SystemExit) as exit_:
        sweep.main(["+experiment=smoke", f"hydra.run.dir={tmp_path}", "compilation_cache_dir=null"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 143 and len(err) == 1 and err[0].startswith("interrupted: ")
    assert signal.getsignal(signal.SIGTERM) is not sweep._terminate  # the handler is the run's alone


def test_missing_results_are_rebuilt_and_analysis_trusts_the_fingerprint(tmp_path, capsys):
    """A complete run is complete only with all its results: with episodes.csv deleted a rerun
    rebuilds it from the last checkpoint, byte for byte, without training. The analysis commands
    rebuild a run from its fingerprint: a hand edit of config.yaml's seed is named and ignored."""
    from airhockey_jax.analysis.saved import load_run

    run = tiny_run()
    execute(run, str(tmp_path), log=lambda s: None)
    table = (tmp_path / "episodes.csv").read_bytes()
    (tmp_path / "episodes.csv").unlink()
    logs = []
    execute(run, str(tmp_path), log=logs.append)
    assert "resumed from the checkpoint after 4 episodes" in logs and not any("nothing to do" in x for x in logs)
    assert not any(x.startswith("[") for x in logs)  # no chunk trained again
    assert (tmp_path / "episodes.csv").read_bytes() == table and (tmp_path / rundir.COMPLETE).exists()
    config = tmp_path / "config.yaml"
    config.write_text(config.read_text().replace("\nseed: 0\n", "\nseed: 7\n"))
    loaded, _, _, _, _ = load_run(str(tmp_path))
    assert loaded.seed == 0 and loaded.agent == run.agent and loaded.conditions == run.conditions
    assert "differs from fingerprint.json in seed (0 -> 7)" in capsys.readouterr().err
    # an agent or episode the run does not have is refused before anything loads or compiles
    from airhockey_jax.analysis.export import export_agent
    from airhockey_jax.analysis.viz import write_video

    with _Compiles() as c:
        with pytest.raises(ConfigError, match=r"seed must be in 0\.\.1"):
            export_agent(str(tmp_path), seed=9)
        with pytest.raises(ConfigError, match="1 evaluation episode"):
            write_video(str(tmp_path), None, None, None, 99)
    assert c.n == 0


def test_damaged_results_of_a_complete_run_are_rebuilt_not_trusted(tmp_path):
    """A truncated episodes.csv (cut mid-row or short of rows) and a damaged summary.json make a
    complete run incomplete: the rerun names them and rebuilds both without training (the table byte for
byte, the summary but for its clock)."""
    from airhockey_jax.analysis.report import report

    run = tiny_run()
    execute(run, str(tmp_path), log=lambda s: None)
    table, summary = (tmp_path / "episodes.csv").read_bytes(), (tmp_path / "summary.json").read_bytes()
    for cut in (table[:len(table) // 2], table[:table.rindex(b"\n", 0, len(table) - 1) + 1]):  # mid-row; one row short
        (tmp_path / "episodes.csv").write_bytes(cut)
        (tmp_path / "summary.json").write_text('{"broken": ')
        with _Compiles() as c, pytest.raises(ConfigError, match="summary.json is missing or damaged"):
            report(str(tmp_path), ["lateral"], str(tmp_path / "report"), "tiny")
        assert c.n == 0 and not (tmp_path / "report").exists()
        logs = []
        execute(run, str(tmp_path), log=logs.append)
        assert any("episodes.csv, summary.json" in x and "rebuilding" in x for x in logs), logs
        assert not any(x.startswith("[") for x in logs)  # no chunk trained again
        assert (tmp_path / "episodes.csv").read_bytes() == table
        untimed = lambda s: {k: v for k, v in json.loads(s).items() if k not in ("wall_s", "startup_s", "wall_s_earlier_processes")}
        assert untimed((tmp_path / "summary.json").read_bytes()) == untimed(summary)
    logs = []
    execute(run, str(tmp_path), log=logs.append)  # intact: complete, nothing to do
    assert any("nothing to do" in x for x in logs)


def test_a_rerun_with_another_condition_list_says_so_in_one_line_and_lost_checkpoints_are_named(tmp_path):
    from airhockey_jax.analysis.saved import load_run

    run = tiny_run()
    execute(run, str(tmp_path), log=lambda s: None)
    with pytest.raises(ConfigError, match=r"another condition list: \['stationary', 'lateral'\] -> \['stationary'\]"):
        execute(tiny_run(conditions=run.conditions[:1]), str(tmp_path), log=lambda s: None)
    import shutil

    shutil.rmtree(tmp_path / rundir.CHECKPOINTS)
    logs = []
    execute(run, str(tmp_path), log=logs.append)  # still complete: its results are there
    assert any("nothing to do" in x for x in logs) and any("checkpoints are gone" in x for x in logs)
    with pytest.raises(ConfigError, match="complete but its checkpoints are gone"):
        load_run(str(tmp_path))


def test_a_full_disk_while_saving_stops_in_one_line_and_leaves_no_temporary(tmp_path, monkeypatch, capsys):
    """orbax reports a full disk as RESOURCE_EXHAUSTED: the run stops with an OSError (ENOSPC),
    its log says why, no temporary file is left; the command prints one line and exits 2."""
    import errno

    import orbax.checkpoint as ocp

    def full(self, *a, **kw):
        from absl import logging as absl_logging

        try:
            raise ValueError("RESOURCE_EXHAUSTED: Error writing file: No space left on device")
        except ValueError:  # as orbax does: a traceback logged through absl, then the error raised
            absl_logging.error("[process=0] Failed to write a file", exc_info=True)
            raise

    monkeypatch.setattr(ocp.CheckpointManager, "save", full)
    with pytest.raises(OSError) as e:
        execute(tiny_run(), str(tmp_path), log=lambda s: None)
    assert e.value.errno == errno.ENOSPC and "after 2 episodes" in str(e.value)
    log_text = (tmp_path / "sweep.log").read_text()
    assert "error: [Errno 28] No space left on device" in log_text
    # the library's traceback is in the run's log, not on the terminal
    assert "Failed to write a file" in log_text and "Traceback" in log_text
    assert "Failed to write a file" not in capsys.readouterr().err
    assert not [p for p in tmp_path.rglob("*.tmp*")] and not (tmp_path / "summary.json").exists()
    monkeypatch.setattr(sweep, "execute", lambda run, out_dir, log: (_ for _ in ()).throw(e.value))
    with pytest.raises(SystemExit) as exit_:
        sweep.main(["+experiment=smoke", f"hydra.run.dir={tmp_path}", "compilation_cache_dir=null"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and err[0].startswith("error: cannot write ")


def test_a_dangling_link_as_the_output_directory_is_named(tmp_path):
    (tmp_path / "out").symlink_to(tmp_path / "gone")
    with pytest.raises(ConfigError, match=r"symbolic link to .*gone, which does not exist"):
        execute(tiny_run(), str(tmp_path / "out"), log=lambda s: None)


def test_a_start_that_failed_before_any_result_does_not_block_the_directory(tmp_path):
    """A fingerprint with no checkpoint and no result (a start that failed while compiling) leaves
    nothing to keep: another configuration may start there. A damaged fingerprint is named."""
    from airhockey_jax.config import to_dict

    run = tiny_run()
    fp = lambda r: rundir.result_config(to_dict(r))
    rundir.begin(str(tmp_path), fp(dataclasses.replace(run, seed=5)))
    assert rundir.inspect(str(tmp_path), fp(run), run.n_episodes, run.chunk_episodes,
                          run.agent.readout.trials_per_update) == rundir.Prior()
    for damaged in ("null", json.dumps({**fp(run), "n_episodes": "4"})):
        (tmp_path / rundir.FINGERPRINT).write_text(damaged)
        with pytest.raises(ConfigError, match="fingerprint.json is damaged"):
            rundir.inspect(str(tmp_path), fp(run), run.n_episodes, run.chunk_episodes,
                          run.agent.readout.trials_per_update)


def test_report_of_an_unfinished_run_says_so(tmp_path):
    from airhockey_jax.analysis.saved import load_run

    run = tiny_run()
    with pytest.raises(_Interrupt):
        execute(run, str(tmp_path), log=_interrupt_after(2))
    with pytest.raises(ConfigError, match=r"has not finished \(2 of 4 episodes checkpointed\)"):
        load_run(str(tmp_path))


def test_an_option_added_since_a_run_defaults_to_that_run(tmp_path):
    """A fingerprint written before an option existed lacks its key: the run is the same
    configuration while the option keeps its default (which is the behaviour that wrote it), and
    another configuration once it does not; a key absent from the old run counts at any depth."""
    from airhockey_jax.config import PrimitiveConfig
    from airhockey_jax.config import to_dict

    run = tiny_run()
    old = rundir.result_config(to_dict(run))
    del old["env"]["primitives"]["commit"]
    for c in old["conditions"]:
        del c["mismatch_cv"]
    rundir.begin(str(tmp_path), old)
    (tmp_path / "episodes.csv").write_text("")  # a run with a result: another configuration may not mix in
    fresh = lambda r: rundir.result_config(to_dict(r))
    assert rundir.inspect(str(tmp_path), fresh(run), run.n_episodes, run.chunk_episodes,
                          run.agent.readout.trials_per_update).episodes_done == 0
    committed = dataclasses.replace(run, env=dataclasses.replace(run.env, primitives=PrimitiveConfig(commit=True)))
    with pytest.raises(ConfigError, match=r"env\.primitives\.commit \('<absent>' -> True\)"):
        rundir.inspect(str(tmp_path), fresh(committed), run.n_episodes, run.chunk_episodes,
                          run.agent.readout.trials_per_update)
    cv = dataclasses.replace(run, conditions=(dataclasses.replace(run.conditions[0], mismatch_cv=0.3),) + run.conditions[1:])
    with pytest.raises(ConfigError, match=r"conditions\[0\]\.mismatch_cv \('<absent>' -> 0\.3\)"):
        rundir.inspect(str(tmp_path), fresh(cv), run.n_episodes, run.chunk_episodes,
                          run.agent.readout.trials_per_update)


def test_an_option_whose_default_changed_behaviour_means_its_old_value_where_absent(tmp_path):
    """`reservoir.input_product` came with a default that a CPU run records as multiplicities,
    not what older runs did (weights): a fingerprint without it is the weights' configuration,
    and resuming it with multiplicities is another configuration whose message says what the
    old run did."""
    from airhockey_jax.config import to_dict

    run = tiny_run()
    old = rundir.result_config(to_dict(run))
    del old["agent"]["reservoir"]["input_product"]
    rundir.begin(str(tmp_path), old)
    (tmp_path / "episodes.csv").write_text("")
    with_product = lambda p: rundir.result_config(to_dict(dataclasses.replace(
        run, agent=dataclasses.replace(run.agent, reservoir=dataclasses.replace(run.agent.reservoir, input_product=p)))))
    inspect = lambda fp: rundir.inspect(str(tmp_path), fp, run.n_episodes, run.chunk_episodes,
                                        run.agent.readout.trials_per_update)
    assert inspect(with_product("weights")).episodes_done == 0
    with pytest.raises(ConfigError, match=r"agent\.reservoir\.input_product \('<absent: weights>' -> 'multiplicities'\)"):
        inspect(with_product("multiplicities"))
