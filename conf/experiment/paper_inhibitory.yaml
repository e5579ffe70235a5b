# @package _global_
# Both of the paper's experiments on a reservoir whose input synapses are half inhibitory
# (agent.reservoir.inhibitory_fraction=0.5: the chip's GABA-type DPI synapse), Eq. 1 as printed
# at the step size that moves the readout's bias as fast as the default set-up's step does:
# 2.5e-7 x (73.7 / 27.7)^2, the norm of the mean filtered counts falling from 73.7 to 27.7
# (experiments/mechanism/prescreen.md). A chip-plausible reservoir, not the default: on the
# reported seeds it meets the same 3 of 8 targets as the default (experiments/mechanism/).
defaults:
  - paper
  - _self_
name: paper_inhibitory
agent:
  reservoir:
    inhibitory_fraction: 0.5
  readout:
    learning_rate: 1.7675e-6
