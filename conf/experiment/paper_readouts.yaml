# @package _global_
# Both of the paper's experiments (conf/experiment/paper.yaml) with three readout rules side by
# side, as lanes of one program: 8 conditions x 3 rules x 10 seeds = 240 lanes. Conditions are
# named <condition>@<rule>; `python -m airhockey_jax.analysis.report RUN --experiment encoding_range
# --variant damped` reports one rule under the paper's condition names.
#   eq1:             the paper's Eq. 1 as printed (the defaults)
#   damped:          conf/experiment/paper_damped.yaml (mean-direction damping 0.98 at lr 5e-6)
#   damped_warmup10: damped with the step size ramped up over the first 10 updates, which freed
#                    the damped rule's stuck tuning seed (experiments/calibration/README.md)
defaults:
  - paper
  - _self_
name: paper_readouts
readout_variants:
  - {name: eq1}
  - {name: damped, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6}}
  - {name: damped_warmup10, readout: {mean_direction_damping: 0.98, learning_rate: 5.0e-6, warmup_updates: 10}}
