# @package _global_
# The CPU-sized fidelity screen (experiments/fidelity/): the three speed-range conditions where
# Eq. 1 as printed falls furthest short, 4 tuning seeds (never the reported seeds 0-9), 400
# episodes, 1020 neurons; experiments/calibration/fidelity_screen.sh runs one program per probe.
name: fidelity_screen
seed: 1000
n_seeds: 4
n_episodes: 400
chunk_episodes: 100
conditions:
  - {name: speed_0.7-0.9, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: -90.0, panel: encoding range}
  - {name: speed_0.7-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0, panel: encoding range}
  - {name: speed_1.0-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
