# @package _global_
# Calibration on the tuning seeds: does the pyramidal friction cone (a speed option,
# experiments/benchmarks/levers.md) learn as the reference's elliptic cone does? Run twice, once
# per cone (the cone is a table setting, not a lane variant):
#   python -m airhockey_jax.sweep +experiment=cone_check hydra.run.dir=outputs/cone_check_elliptic
#   python -m airhockey_jax.sweep +experiment=cone_check env.table.cone=pyramidal env.table.rim_friction=1.0 \
#       hydra.run.dir=outputs/cone_check_pyramidal
# 2 conditions x 4 tuning seeds, 400 episodes, the damped rule with a 10-update warm-up: small
# enough for a 2-core CPU (about 6 minutes a run).
name: cone_check
seed: 1000
n_seeds: 4
n_episodes: 400
chunk_episodes: 100
eval_episodes: 20
conditions:
  - speed_1.0-1.5
  - speed_0.7-1.5
agent:
  readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10}
