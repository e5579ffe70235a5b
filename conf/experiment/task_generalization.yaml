# @package _global_
# Paper Fig. 2c right: four conditions of increasing difficulty, 10 seeds x 2000 episodes.
# The paper gives no launch speed for the constant lateral launch (1.2 m/s here, mid-range)
# and no axis for the 0.10 m position window (along x, the distance from the robot, here).
name: task_generalization
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - {name: stationary, x_m: 1.0, y_m: 0.0, x_window_m: 0.0, speed_min_mps: 0.0, speed_max_mps: 0.0, heading_deg: -90.0}
  - {name: lateral_constant, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0}
  - {name: speed_1.0-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0}
  - {name: speed_1.0-1.5_window_0.10, x_m: 1.0, y_m: 0.45, x_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0}
