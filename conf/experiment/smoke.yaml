# @package _global_
# A small run that finishes in a few minutes on a laptop CPU (2 cores), compilation included:
# the stationary puck and the constant-speed lateral launch, 2 seeds, 256 neurons.
name: smoke
n_seeds: 2
n_episodes: 100
chunk_episodes: 50
eval_episodes: 4
conditions:
  - {name: stationary, x_m: 1.0, y_m: 0.0, x_window_m: 0.0, speed_min_mps: 0.0, speed_max_mps: 0.0, heading_deg: -90.0}
  - {name: lateral_constant, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0}
agent:
  reservoir:
    n_neurons: 256
  readout:
    learning_rate: 1.0e-6
