# @package _global_
# Beyond the paper: sensor noise and latency (agent/sensor.py) on the speed [1.0, 1.5] launch,
# every value a lane of one program: the observation delayed by 0-3 control steps (20-60 ms),
# and Gaussian noise on the puck's observed position and velocity at three levels.
# experiments/sensor/ holds the runs and the command for each size.
name: sensor_study
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - speed_1.0-1.5
  - {like: speed_1.0-1.5, name: delay_1, sensor_delay_steps: 1}
  - {like: speed_1.0-1.5, name: delay_2, sensor_delay_steps: 2}
  - {like: speed_1.0-1.5, name: delay_3, sensor_delay_steps: 3}
  - {like: speed_1.0-1.5, name: noise_5mm, sensor_position_noise_m: 0.005, sensor_velocity_noise_mps: 0.05}
  - {like: speed_1.0-1.5, name: noise_10mm, sensor_position_noise_m: 0.01, sensor_velocity_noise_mps: 0.1}
  - {like: speed_1.0-1.5, name: noise_20mm, sensor_position_noise_m: 0.02, sensor_velocity_noise_mps: 0.2}
