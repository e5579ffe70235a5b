"""The paper comparison of a run's summary, against hand-computed values."""

import numpy as np

from airhockey_jax.analysis import results
from airhockey_jax.running import rundir


def test_paper_comparison_hand_computed():
    names = ["speed_0.7-0.9", "speed_0.5-2.0", "not_in_paper"]
    success = np.zeros((3, 4, 400), bool)
    success[0, :, 100:] = True  # all seeds succeed from episode 101 on
    success[1, :, ::2] = True  # every other episode: 50 %
    rows = results.paper_comparison(results.summarize(names, success), success, names)
    assert [r["condition"] for r in rows] == names[:2]
    fast, wide = rows
    # trailing 30-episode average reaches 97 % only when 30 of 30 succeed: 0-based 129, episode 130
    assert fast["episodes_to_paper_level"] == 130
    assert fast["final_success"] == 1.0 and fast["final_gap_points"] == 3.0
    assert fast["final_within_5_points"] and fast["episodes_within_factor_2"]  # 130 <= 2 x 150
    assert wide["final_success"] == 0.5 and wide["final_gap_points"] == -36.0
    assert not wide["final_within_5_points"] and wide["episodes_to_paper_level"] is None
    assert "episodes_within_factor_2" not in wide  # the paper gives an asymptote only
    table = results.paper_table(rows)
    assert "| speed_0.7-0.9 |" in table and "not reached (best 50 %)" in table


def test_policy_statistics_hand_computed():
    """Fig. 2a/b's numbers on two hand-made episodes of 4 steps (0.02 s each): the first touches
    the puck at step 2 and switches home -> forward once; the second never touches it, ends
    after step 2 (its last step does not count) and switches twice."""
    traj = {
        "distance_m": np.array([[[0.30, 0.10, 0.05, 0.01], [0.30, 0.20, 0.09, 0.01]]]),
        "valid": np.array([[[1, 1, 1, 1], [1, 1, 1, 0]]], bool),
        "action": np.array([[[0, 0, 1, 1], [0, 1, 0, 1]]]),
        "p_forward": np.array([[[0.5, 0.5, 1.0, 1.0], [0.5, 0.5, 0.5, 0.0]]]),
    }
    st = results.policy_statistics(traj, dt_s=0.02, contact_distance_m=0.08)
    assert st["contact_time_mean_s"] == 0.04 and st["contact_time_std_s"] == 0.0
    assert st["miss_rate"] == 0.5
    # 5 valid steps at p = 0.5 (1 bit each) and 2 at p = 1 (0 bits) of 7
    assert abs(st["policy_entropy_bits"] - 5 / 7) < 1e-9
    assert st["action_switches_per_episode"] == 1.5


def test_a_failed_atomic_write_leaves_the_old_file_and_no_temporary(tmp_path):
    """A write that fails half-way (a full disk; here a value that cannot be written) keeps the
    previous file whole and removes its temporary."""
    import pytest

    path = tmp_path / "summary.json"
    rundir.atomic_write(str(path), "old")
    with pytest.raises(TypeError):
        rundir.atomic_write(str(path), 123)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["summary.json"]
