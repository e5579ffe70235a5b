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
  - speed_0.7-0.9
  - speed_0.7-1.5
  - speed_1.0-1.5
