# @package _global_
# Beyond the paper: device mismatch (agent.reservoir.mismatch_cv, per neuron and parameter) on
# the narrow speed range, where a timed wait is needed, and on [1.0, 1.5]; every value a lane of
# one program (a condition's mismatch_cv scales the same draws). experiments/mismatch/ holds the
# runs and the command for each size.
name: mismatch_study
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - {like: speed_0.7-0.9, name: narrow_cv0, mismatch_cv: 0.0, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_0.7-0.9, name: narrow_cv0.05, mismatch_cv: 0.05, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_0.7-0.9, name: narrow_cv0.1, mismatch_cv: 0.1, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_0.7-0.9, name: narrow_cv0.2, mismatch_cv: 0.2, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_0.7-0.9, name: narrow_cv0.3, mismatch_cv: 0.3, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_0.7-0.9, name: narrow_cv0.5, mismatch_cv: 0.5, panel: "mismatch, speed [0.7, 0.9]"}
  - {like: speed_1.0-1.5, name: fast_cv0, mismatch_cv: 0.0, panel: "mismatch, speed [1.0, 1.5]"}
  - {like: speed_1.0-1.5, name: fast_cv0.05, mismatch_cv: 0.05, panel: "mismatch, speed [1.0, 1.5]"}
  - {like: speed_1.0-1.5, name: fast_cv0.1, mismatch_cv: 0.1, panel: "mismatch, speed [1.0, 1.5]"}
  - {like: speed_1.0-1.5, name: fast_cv0.2, mismatch_cv: 0.2, panel: "mismatch, speed [1.0, 1.5]"}
  - {like: speed_1.0-1.5, name: fast_cv0.3, mismatch_cv: 0.3, panel: "mismatch, speed [1.0, 1.5]"}
  - {like: speed_1.0-1.5, name: fast_cv0.5, mismatch_cv: 0.5, panel: "mismatch, speed [1.0, 1.5]"}
