# @package _global_
# Both of the paper's experiments (conf/experiment/paper.yaml) with the readout update damped
# along the mean filtered counts: G <- (I - c u u^T) G with c = 0.98 and the learning rate raised
# 20x to 5e-6, so the episode-constant direction keeps 0.4x Eq. 1's step and every other
# direction gets 20x. A documented departure from the paper's Eq. 1 (a preconditioner: the
# policy and the objective are the paper's), chosen on the tuning seeds 1000-1003
# (experiments/calibration/README.md) and checked on the reported seeds
# (experiments/paper_400_episodes_damped/; at full scale on the earlier start:
# experiments/{encoding_range,task_generalization}/start_0.45/damped/).
defaults:
  - paper
  - _self_
name: paper_damped
agent:
  readout:
    mean_direction_damping: 0.98
    learning_rate: 5.0e-6
