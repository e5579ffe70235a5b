"""The paper comparison of a run's summary, against hand-computed values."""

import numpy as np

from airhockey_jax import results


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
