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
  - lateral_constant
  - speed_1.0-1.5
  - speed_0.7-1.5
  - speed_0.5-2.0
readout_variants:
  - {name: eq1}
  - {name: damped_warmup10, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10}}
  - {name: damped_warmup50, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 50}}
  - {name: damped_warmup10_baseline, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10, baseline_rate: 0.05}}
