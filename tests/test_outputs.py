"""What a run leaves a researcher: an agent as a file, a video of its episodes, live curves."""

import csv
import json
import struct

import numpy as np
import pytest
from tiny import tiny_run

from airhockey_jax.analysis import export, viz
from airhockey_jax.analysis.saved import load_run
from airhockey_jax.config import ConfigError
from airhockey_jax.sweep import execute


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished tiny run (kinematic physics, 2 conditions x 2 seeds, 4 episodes in 2 chunks)
    with the TensorBoard logger on."""
    run = tiny_run(logger="tensorboard", eval_episodes=2)
    out = tmp_path_factory.mktemp("run")
    summary = execute(run, str(out), log=lambda s: None)
    return run, out, summary


def test_an_exported_agent_replays_the_runs_evaluation_exactly(finished, tmp_path):
    run, out, summary = finished
    _, _, _, state, _ = load_run(str(out))
    agents = [export.load(export.export_agent(str(out), str(tmp_path / f"s{s}.npz"), "lateral", s)) for s in (0, 1)]
    lane = run.n_seeds + 1  # lateral, seed 1
    np.testing.assert_array_equal(agents[1].weights, np.asarray(state.weights)[lane])
    np.testing.assert_array_equal(agents[1].reservoir.w_in_pA, np.asarray(state.reservoir.w_in_pA)[lane])
    p_forward = []
    for a in agents:
        got, traj = export.evaluate(a)
        for k in export.EVALUATION_FIELDS:
            np.testing.assert_array_equal(got[k], a.evaluation[k])
        assert traj["obs"].shape == (run.eval_episodes, run.env.max_steps, 6)
        p_forward.append(traj["p_forward"])
    # the file's evaluation is the run's own (its summary: the mean over seeds and episodes)
    ev = summary["evaluation"]["lateral"]
    assert np.mean([a.evaluation["success"].mean() for a in agents]) == pytest.approx(ev["success_after"])
    assert not np.array_equal(p_forward[0], p_forward[1])  # two agents, not one


def test_export_and_load_refuse_bad_input(finished, tmp_path):
    _, out, _ = finished
    with pytest.raises(ConfigError, match="no condition 'nope'"):
        export.export_agent(str(out), str(tmp_path / "a.npz"), "nope", 0)
    with pytest.raises(ConfigError, match=r"seed must be in 0\.\.1"):
        export.export_agent(str(out), str(tmp_path / "a.npz"), "lateral", 2)
    with pytest.raises(ConfigError, match="no config.yaml"):
        export.export_agent(str(tmp_path), str(tmp_path / "a.npz"))
    with pytest.raises(ConfigError, match="no such agent file"):
        export.load(str(tmp_path / "missing.npz"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="not an agent file"):
        export.load(str(tmp_path / "junk.npz"))
    (tmp_path / "text.npz").write_text("a text file\n")
    with pytest.raises(ConfigError, match=r"not an agent file \(an \.npz of arrays") as e:
        export.load(str(tmp_path / "text.npz"))
    assert "pickle" not in str(e.value)
    assert not list(tmp_path.glob("a.npz*"))  # nothing half-written


def test_video_has_a_frame_per_control_step(finished, tmp_path):
    from PIL import Image

    run, out, _ = finished
    paths = viz.write_video(str(out), str(tmp_path / "v"), "lateral", 1, episodes=1, log=lambda s: None)
    assert [p[-4:] for p in paths] == [".gif", ".mp4"]
    agent = export.load(export.export_agent(str(out), str(tmp_path / "a.npz"), "lateral", 1))
    with Image.open(paths[0]) as gif:
        assert gif.n_frames == int(agent.evaluation["length"][0])
        assert gif.size[0] > 200 and gif.size[1] > 200
    assert (tmp_path / "v.mp4").stat().st_size > 1000
    with pytest.raises(ConfigError, match="evaluation episode"):
        viz.write_video(str(out), str(tmp_path / "w"), episodes=run.eval_episodes + 1, log=lambda s: None)


def _events(directory):
    """(tag, step, value) of every scalar in the TensorBoard event files under `directory`."""
    from tensorboardX.proto import event_pb2

    rows = []
    for path in sorted(directory.glob("events.out.tfevents.*")):
        data, i = path.read_bytes(), 0
        while i < len(data):  # TFRecord: length (u64), its CRC (u32), the record, its CRC (u32)
            (n,) = struct.unpack("<Q", data[i:i + 8])
            event = event_pb2.Event.FromString(data[i + 12:i + 12 + n])
            rows += [(v.tag, event.step, v.simple_value) for v in event.summary.value if v.HasField("simple_value")]
            i += 16 + n
    return rows


def test_live_curves_are_the_runs_own_numbers(finished):
    run, out, _ = finished
    rows = _events(out / "tensorboard")
    logged = {(tag, step): v for tag, step, v in rows}
    with open(out / "episodes.csv") as f:
        episodes = list(csv.DictReader(f))
    for cond in ("stationary", "lateral"):
        for step in (2, 4):  # the chunks' ends
            mine = [e for e in episodes if e["condition"] == cond and step - 2 <= int(e["episode"]) < step]
            per_seed = [np.mean([float(e["return"]) for e in mine if e["seed"] == str(s)]) for s in range(run.n_seeds)]
            assert logged[(f"{cond}/return_mean", step)] == pytest.approx(np.mean(per_seed), abs=1e-3)  # the CSV has 4 decimals
            lengths = np.mean([int(e["length"]) for e in mine])
            assert logged[(f"{cond}/episode_length_mean", step)] == pytest.approx(lengths, rel=1e-6)
            assert 0.0 <= logged[(f"{cond}/p_forward", step)] <= 1.0
        assert logged[(f"{cond}/update_norm", 4)] > 0  # the readout learned
    assert logged[("throughput/control_steps_per_s", 4)] > 0
    assert {s for _, s, _ in rows} == {2, 4}


def test_nir_graph_holds_the_readout_exactly_and_its_lif_form_is_the_reservoir_without_the_adex_terms(finished, tmp_path):
    import dataclasses

    import nir

    _, out, _ = finished
    agent = export.load(export.export_agent(str(out), str(tmp_path / "a.npz"), "lateral", 0))
    nir.write(str(tmp_path / "a.nir"), export.to_nir(agent))
    graph = nir.read(str(tmp_path / "a.nir"))
    np.testing.assert_array_equal(graph.nodes["readout"].weight, np.asarray(agent.weights).T)
    assert isinstance(graph.nodes["reservoir"], nir.CubaLIF) and isinstance(graph.nodes["spike_filter"], nir.LI)
    _, traj = export.evaluate(agent)
    obs = traj["obs"][0][traj["valid"][0]]
    # with the AdEx terms off (no feedback, adaptation or refractory period) the reservoir is the
    # graph's CubaLIF: the same window counts but for float rounding at the threshold
    rcfg = dataclasses.replace(agent.run.agent.reservoir, feedback_gain=0.0, ahp_jump_pA=0.0, refractory_ms=0.0)
    plain_run = dataclasses.replace(agent.run, agent=dataclasses.replace(agent.run.agent, reservoir=rcfg))
    plain = dataclasses.replace(agent, run=plain_run,
                                reservoir=agent.reservoir.replace(refractory_ms=0 * agent.reservoir.refractory_ms))
    same = export.lif_agreement(plain, export.to_nir(plain), obs)
    assert same["mean_count_adex"] > 0.1 and same["equal_counts"] >= 0.98, same
    # the default's AdEx terms make it differ: the agreement is a figure, reported
    default = export.lif_agreement(agent, graph, obs)
    assert default["equal_counts"] < same["equal_counts"] and np.isfinite(default["count_correlation"])


def test_mechanism_measures_a_finished_run_and_refuses_unknown_conditions(finished, tmp_path):
    from airhockey_jax.analysis import mechanism

    run, out, _ = finished
    with pytest.raises(ConfigError, match="no condition"):
        mechanism.analyse(str(out), ["nope"], out_dir=str(tmp_path / "m"))
    with pytest.raises(ConfigError, match="updates must be >= 2"):
        mechanism.analyse(str(out), updates=1, out_dir=str(tmp_path / "m"))
    assert not (tmp_path / "m").exists()  # nothing written before the arguments are checked
    got = mechanism.analyse(str(out), ["lateral"], updates=2, out_dir=str(tmp_path / "m"), log=lambda s: None)
    lane = got["conditions"]["lateral"]
    assert len(lane["seeds"]) == run.n_seeds and lane["seeds"][0]["steps"] > 0
    assert 0 < lane["mean"]["fisher_share_u"] <= 1 and lane["mean"]["rho"] is None  # no timing direction given
    assert json.loads((tmp_path / "m" / "mechanism.json").read_text()) == got
    assert (tmp_path / "m" / "mechanism_lateral.png").stat().st_size > 0


def test_fig2c_reads_a_runs_table_back_and_refuses_mismatched_reports(finished, tmp_path):
    run, out, summary = finished
    names, success, untrained = viz.read_report(str(out))
    _, _, _, _, metrics = load_run(str(out))
    assert names == [c.name for c in run.conditions]
    np.testing.assert_array_equal(success, np.asarray(metrics["success"]).astype(bool))
    assert untrained == {n: v["success_before"] for n, v in summary["evaluation"].items()}
    viz.fig2c([f"rule={out}", str(out)], str(tmp_path / "f.png"))
    assert (tmp_path / "f.png").stat().st_size > 0
    with pytest.raises(ConfigError, match="not the first report's"):
        viz.fig2c([str(out), f"{out}+{out}"], str(tmp_path / "g.png"))
    with pytest.raises(ConfigError, match="holds no episodes"):
        viz.fig2c([str(tmp_path)], str(tmp_path / "h.png"))


def test_analysis_commands_refuse_an_output_they_cannot_write_before_any_work(finished, tmp_path):
    from airhockey_jax.analysis.report import report

    _, out, _ = finished
    afile = tmp_path / "a_file"
    afile.write_text("x")
    with pytest.raises(ConfigError, match="must be a directory"):
        report(str(out), ["lateral"], str(afile), "tiny")
    with pytest.raises(ConfigError, match="is a file, not a directory"):
        export.export_agent(str(out), str(afile / "a.npz"), "lateral", 0)
    with pytest.raises(ConfigError, match="no such run directory"):
        export.export_agent(str(tmp_path / "nowhere"))
    assert afile.read_text() == "x"


def test_analysis_commands_do_not_print_mjx_s_missing_backend_lines():
    """MJX prints "Failed to import warp" at import when warp-lang is absent: the package imports
    it silently (physics.import_mjx), so an analysis command's output is its own."""
    import subprocess
    import sys

    code = ("import sys; sys.modules['warp'] = None\n"  # as on a machine without warp-lang
            "import airhockey_jax.analysis.report, airhockey_jax.analysis.viz, airhockey_jax.physics.mjx_backends\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "Failed to import warp" not in out.stdout + out.stderr
