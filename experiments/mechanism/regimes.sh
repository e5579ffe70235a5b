#!/bin/bash
# The regimes of experiments/mechanism/README.md, one a line: name | step-size scale | overrides
# of the default set-up. The scale multiplies both rules' step sizes (Eq. 1's 2.5e-7, the damped
# rule's 5e-6) by (|m|_base / |m|_regime)^2, |m| the norm of the mean filtered counts at the
# untrained start (prescreen.sh, mean over the four encoding ranges): Eq. 1's bias logit step
# scales as |m|^2 alpha, so every regime moves its bias as fast as the default set-up does.
# Sourced by prescreen.sh (which ignores the scale) and train.sh.
REGIMES=(
  "base|1|"
  "inhibitory_0.5|7.07|agent.reservoir.inhibitory_fraction=0.5"
  "mismatch_0.5|0.451|agent.reservoir.mismatch_cv=0.5"
  "adaptation_400|6.85|agent.reservoir.ahp_jump_pA=400"
  "weight_20|13.2|agent.reservoir.weight_pA=20"
  "filter_8|0.104|agent.readout.filter_frames=8"
  "trials_8|1|agent.readout.trials_per_update=8"
  "chip|15|agent.reservoir.inhibitory_fraction=0.5 agent.reservoir.mismatch_cv=0.5 agent.reservoir.ahp_jump_pA=400"
  # chosen from the prescreen of the first eight, as the chip-plausible settings it ranks lowest in
  # Fisher share along u (prescreen.md: the predictions, written before these two ran)
  "inhibitory_0.75|45.5|agent.reservoir.inhibitory_fraction=0.75"
  "inhibitory_0.5_weight_30|40.4|agent.reservoir.inhibitory_fraction=0.5 agent.reservoir.weight_pA=30"
)
