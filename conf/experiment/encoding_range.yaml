# @package _global_
# Paper Fig. 2c left (+ the discussion's [0.5, 2.0]): lateral launches with speed ranges of
# growing width; the encoder's velocity range follows each condition's maximum speed.
name: encoding_range
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - {name: speed_0.7-0.9, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: -90.0}
  - {name: speed_0.7-1.2, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.2, heading_deg: -90.0}
  - {name: speed_0.7-1.5, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0}
  - {name: speed_0.5-2.0, x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: -90.0}
