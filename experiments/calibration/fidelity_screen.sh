#!/bin/bash
# Screen of the modelling choices the paper leaves open, under Eq. 1 as printed, on the tuning
# seeds (never the reported seeds 0-9): each probe is one program of EXPERIMENT (default
# `paper`: the 8 conditions) x SEEDS tuning seeds x the probe's learning-rate variants; the
# probes run side by side. Run from the repository root:
#   bash experiments/calibration/fidelity_screen.sh [OUT_DIR] [PROBE ...]
# EPISODES (default 2000), SEEDS (default 4), STEP_TIMEOUT_S (default none), PARALLEL (default:
# all probes at once) and ONE_RATE (1: each probe's first learning rate only) size it; the CPU
# screen is `EXPERIMENT=fidelity_screen EPISODES=400 PARALLEL=1 ONE_RATE=1`. Each probe's
# summary.json lands in OUT_DIR/<probe>/; `python experiments/calibration/fidelity_table.py
# OUT_DIR` prints the table.
set -u
out=${1:-outputs/fidelity_screen}; shift || true
mkdir -p "$out"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
cap=(); [ -n "${STEP_TIMEOUT_S:-}" ] && cap=(timeout "$STEP_TIMEOUT_S")
sgd='[{name: lr2.5e-7, readout: {learning_rate: 2.5e-7}}, {name: lr5e-7, readout: {learning_rate: 5e-7}}]'
sgd_hi='[{name: lr5e-7, readout: {learning_rate: 5e-7}}, {name: lr1e-6, readout: {learning_rate: 1e-6}}, {name: lr2e-6, readout: {learning_rate: 2e-6}}]'
adam='[{name: lr1e-4, readout: {learning_rate: 1e-4}}, {name: lr3e-5, readout: {learning_rate: 3e-5}}]'
adam_mid='[{name: lr1e-4, readout: {learning_rate: 1e-4}}, {name: lr2.5e-4, readout: {learning_rate: 2.5e-4}}]'
adam_pred='[{name: lr1e-3, readout: {learning_rate: 1e-3}}, {name: lr8e-3, readout: {learning_rate: 8e-3}}]'  # up to the predecessor's step in this filter's units
adam_decay='[{name: lr1e-4_hl250, readout: {learning_rate: 1e-4, lr_half_life_updates: 250}}, {name: lr2.5e-4_hl250, readout: {learning_rate: 2.5e-4, lr_half_life_updates: 250}}]'  # halved every 250 updates (500 episodes)
adam_halflife='[{name: lr1e-4_hl500, readout: {learning_rate: 1e-4, lr_half_life_updates: 500}}, {name: lr1.5e-4_hl150, readout: {learning_rate: 1.5e-4, lr_half_life_updates: 150}}]'  # the half-life either side of 250
sgd_decay='[{name: lr1e-6_hl250, readout: {learning_rate: 1e-6, lr_half_life_updates: 250}}, {name: lr2e-6_hl250, readout: {learning_rate: 2e-6, lr_half_life_updates: 250}}]'  # Eq. 1 as a plain step, 4-8x the default, halved every 250 updates
adam_hi='[{name: lr1e-3, readout: {learning_rate: 1e-3}}, {name: lr4e-3, readout: {learning_rate: 4e-3}}]'  # up to the predecessor's 0.004
ref="env.table.puck_damping_Nspm=0.005"  # the reference model's puck damping: every probe names its physics
nofric="env.table.puck_damping_Nspm=0.0"
part="agent.reservoir.connectivity=partition"
reach="env.arm.ik_max_radius_m=1.40"
neuron="agent.reservoir.feedback_threshold_pA=200.0 agent.reservoir.feedback_norm_pA=160.0 agent.reservoir.feedback_gain=1.5"
elastic="env.table.rim_solref=[0.0075,0.01] env.table.mallet_solref=[0.02,0.03]"  # a tenth of the reference's damping ratios
preroll="agent.reservoir.preroll_windows=5"
width="agent.encoder.width_factor=0.75"  # the predecessor's tuning width, in cell spacings
span="agent.encoder.velocity_span=launch"  # the v_y cells over the condition's launch speeds
declare -A probe=(); order=()  # probe name -> "overrides|learning-rate variants"; the default order
def() { probe[$1]=$2; order+=("$1"); }
def base "$ref|$sgd"
def frictionless "$nofric|$sgd"
def partition "$ref $part|$sgd_hi"
def reach_1.40 "$ref $reach|$sgd"
def neuron_exp "$ref $neuron|$sgd"
def adam "$ref agent.readout.optimizer=adam|$adam"
def adam_high "$ref agent.readout.optimizer=adam|$adam_hi"
def predecessor "$ref $part agent.readout.optimizer=adam|$adam"
def frictionless_adam "$nofric agent.readout.optimizer=adam|$adam"
def combined "$nofric $part $reach $neuron|$sgd_hi"
def combined_adam "$nofric $part $reach $neuron agent.readout.optimizer=adam|$adam"
def elastic "$ref $elastic|$sgd"
def paper_physics_adam "$nofric $elastic agent.readout.optimizer=adam|$adam"
def preroll "$ref $preroll auto_reset=false|$sgd"  # the fixed schedule: auto-reset would pre-roll the next pair at every step
def width_0.75 "$ref $width|$sgd"
def launch_span "$ref $span|$sgd"
def frictionless_adam_width "$nofric $width agent.readout.optimizer=adam|$adam"  # the best CPU mean with the tuning width
def commit "$ref env.primitives.commit=true|$sgd"  # a started primitive runs to its end ("executed as open-loop trajectories")
def candidates_adam "$ref $elastic $width agent.readout.optimizer=adam|$adam"  # the three full-scale candidates together
# the predecessor's readout start N(0, 0.1): its filter adds 5 (1 - exp(-0.5)) = 1.97 times the counts where ours adds them once, so 0.2 here
def predecessor_init "$ref agent.readout.optimizer=adam agent.readout.init_std=0.2|$adam_pred"
def sparse_inputs "$nofric agent.readout.optimizer=adam agent.reservoir.weight_pA=30.0|$adam_mid"  # half the input weight: sparser, more selective responses
# the predecessor's NMDA-type input synapses (the chip's slow synapse, about 100 ms), at a tenth of
# the jump so that the mean input current (jump x rate x tau) stays the default's
def nmda_synapse "$ref agent.reservoir.tau_syn_ms=100.0 agent.reservoir.weight_pA=6.0|$sgd"
def chip_noise "$ref agent.reservoir.noise_pA=50.0|$sgd"  # white membrane noise: a stationary I_mem std of about 50 sqrt(tau_mem / 2 dt) = 160 pA
def frictionless_adam_decay "$nofric agent.readout.optimizer=adam|$adam_decay"  # frictionless_adam with a decaying step
# a quarter of the input weight: 35 % of the neurons active per step instead of 92 %, and 41 % of
# the features' second moment varying within an episode instead of 10.5 % (feature_structure.py)
def sparse_15 "$ref agent.reservoir.weight_pA=15.0|$sgd_hi"
def sparse_15_adam_decay "$nofric agent.readout.optimizer=adam agent.reservoir.weight_pA=15.0|$adam_decay"
def frictionless_adam_halflife "$nofric agent.readout.optimizer=adam|$adam_halflife"
def frictionless_sgd_decay "$nofric|$sgd_decay"  # the decaying step without Adam
def adaptation "$nofric agent.readout.optimizer=adam agent.reservoir.ahp_jump_pA=400.0|$adam_mid"  # 10x the adaptation jump: responses to change
names=("$@"); [ ${#names[@]} -eq 0 ] && names=("${order[@]}")
for name in "${names[@]}"; do
  [ -n "${probe[$name]:-}" ] || { echo "unknown probe $name; the probes: ${order[*]}" >&2; exit 2; }
done
run_probe() {
  local name=$1 spec=${probe[$1]}
  local variants=${spec#*|}
  [ "${ONE_RATE:-0}" = 1 ] && variants="${variants%%\}\}, *}}}]"  # the list's first entry only
  "${cap[@]}" python -m airhockey_jax.sweep +experiment=${EXPERIMENT:-paper} name="$name" seed=1000 \
      n_seeds=${SEEDS:-4} n_episodes=${EPISODES:-2000} chunk_episodes=$(( ${EPISODES:-2000} / 4 )) \
      hydra.run.dir="$out/$name" "readout_variants=$variants" ${spec%%|*} > "$out/$name.log" 2>&1
  echo "$name: exit $? ($(date -u +%T))"
}
n=0
for name in "${names[@]}"; do
  run_probe "$name" &
  n=$((n + 1)); [ -n "${PARALLEL:-}" ] && [ $((n % PARALLEL)) -eq 0 ] && wait
done
wait
