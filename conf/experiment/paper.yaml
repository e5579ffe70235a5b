# @package _global_
# Both of the paper's experiments as one program: the 4 task-generalization conditions and the
# 4 encoding ranges, 10 seeds x 2000 episodes, 1020 neurons (see the two experiment files).
name: paper
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - {name: stationary, x_m: 1.0, y_m: 0.0, x_window_m: 0.0, speed_min_mps: 0.0, speed_max_mps: 0.0, heading_deg: -90.0, panel: task generalization}
  - {name: lateral_constant, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0, panel: task generalization}
  - {name: speed_1.0-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  - {name: speed_1.0-1.5_window_0.10, x_m: 1.0, y_m: 0.45, x_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  - {name: speed_0.7-0.9, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: -90.0, panel: encoding range}
  - {name: speed_0.7-1.2, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.2, heading_deg: -90.0, panel: encoding range}
  - {name: speed_0.7-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0, panel: encoding range}
  - {name: speed_0.5-2.0, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: -90.0, panel: encoding range}
