# @package _global_
# Paper Fig. 2c right: four conditions of increasing difficulty, 10 seeds x 2000 episodes.
# The paper gives no launch speed for the constant lateral launch (1.2 m/s here, mid-range)
# and no axis for the 0.10 m position window (along x, the distance from the robot, here).
name: task_generalization
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - stationary
  - lateral_constant
  - speed_1.0-1.5
  - speed_1.0-1.5_window_0.10
