# @package _global_
# Both of the paper's experiments with the departure that comes closest to the paper's Fig. 2c
# on the reported seeds (6 of 8 targets; experiments/setup/README.md): the readout update damped
# along the mean filtered counts (c = 0.98 at lr 5e-6, conf/experiment/paper_damped.yaml) with
# its step ramped up over the first 10 updates, and both primitives 0.45 s long instead of the
# default 0.6 s. Departs from the paper's Eq. 1 (a preconditioner and a warm-up) and from the
# project's default stroke; chosen on the tuning seeds 1000-1003 (experiments/setup/screens/).
defaults:
  - paper
  - _self_
name: paper_closest
env:
  primitives:
    home_duration_s: 0.45
    forward_duration_s: 0.45
agent:
  readout:
    mean_direction_damping: 0.98
    learning_rate: 5.0e-6
    warmup_updates: 10
