# @package _global_
# Paper Fig. 2c left (+ the discussion's [0.5, 2.0]): lateral launches with speed ranges of
# growing width; the encoder's velocity range follows each condition's maximum speed.
name: encoding_range
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
conditions:
  - speed_0.7-0.9
  - speed_0.7-1.2
  - speed_0.7-1.5
  - speed_0.5-2.0
