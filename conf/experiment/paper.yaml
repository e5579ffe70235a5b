# @package _global_
# Both of the paper's experiments as one program: the 4 task-generalization conditions and the
# 4 encoding ranges, 10 seeds x 2000 episodes, 1020 neurons (see the two experiment files).
name: paper
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - stationary
  - lateral_constant
  - speed_1.0-1.5
  - speed_1.0-1.5_window_0.10
  - speed_0.7-0.9
  - speed_0.7-1.2
  - speed_0.7-1.5
  - speed_0.5-2.0
