# @package _global_
# Calibration on the tuning seeds (never the reported seeds 0-9): the readout rules that
# experiments/calibration/README.md weighs against each other, side by side as lanes of one
# program, on the conditions where they differ: the lateral launch (where a seed can get stuck),
# the [1.0, 1.5] task condition and the two widest encoding ranges. 4 rules x 4 conditions x 16
# seeds = 256 lanes, 800 episodes.
name: tuning_readouts
seed: 1000
n_seeds: 16
n_episodes: 800
chunk_episodes: 100
conditions:
  - {name: lateral_constant, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0, panel: task generalization}
  - {name: speed_1.0-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  - {name: speed_0.7-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0, panel: encoding range}
  - {name: speed_0.5-2.0, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: -90.0, panel: encoding range}
readout_variants:
  - {name: eq1}
  - {name: damped_warmup10, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10}}
  - {name: damped_warmup50, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 50}}
  - {name: damped_warmup10_baseline, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10, baseline_rate: 0.05}}
