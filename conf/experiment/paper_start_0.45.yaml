# @package _global_
# Both of the paper's experiments with the moving pucks started at the earlier (1.0, 0.45) m
# toward -y (conf/conditions.yaml, `*_start_0.45`), for rerunning runs made with that start.
name: paper_start_0.45
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - stationary
  - lateral_constant_start_0.45
  - speed_1.0-1.5_start_0.45
  - speed_1.0-1.5_window_0.10_start_0.45
  - speed_0.7-0.9_start_0.45
  - speed_0.7-1.2_start_0.45
  - speed_0.7-1.5_start_0.45
  - speed_0.5-2.0_start_0.45
