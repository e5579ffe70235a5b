#!/bin/bash
# The follow-up runs of experiments/mechanism/README.md, one GPU command (repository root, the
# wheels of experiments/benchmarks/README.md installed):
#   bash experiments/mechanism/followup.sh OUT_DIR
# 1. inhibitory_reported: the regime `inhibitory_0.5` (regimes.sh) on the reported seeds 0-9 at
#    full scale, Eq. 1 as printed and the damped rule as lanes (the result, not a choice);
# 2. size_N: the closest departure (`+experiment=paper_closest`) on the four encoding ranges,
#    tuning seeds 1000-1003, N = 255, 510, 1020 neurons, the step size scaled as 1 / N.
set -u
cd "$(dirname "$0")/../.."
out=$1
mkdir -p "$out"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
keep() {  # name run_dir
  mkdir -p "$out/$1"
  [ -f "$2/episodes.csv" ] && gzip -c "$2/episodes.csv" > "$out/$1/episodes.csv.gz"
  [ -f "$2/summary.json" ] && cp "$2/summary.json" "$2/config.yaml" "$out/$1/"
}
date -u +%T
( d=/tmp/followup/inhibitory_reported
  timeout ${SWEEP_S:-540} python -m airhockey_jax.sweep +experiment=paper name=inhibitory_reported chunk_episodes=200 \
    hydra.run.dir=$d compilation_cache_dir=/tmp/followup/cache agent.reservoir.inhibitory_fraction=0.5 \
    "readout_variants=[{name: eq1, readout: {learning_rate: 1.7675e-6}}, {name: damped, readout: {mean_direction_damping: 0.98, learning_rate: 3.535e-5, warmup_updates: 10}}]" \
    > "$out/inhibitory_reported.log" 2>&1
  echo "inhibitory_reported exit $? $(date -u +%T)" | tee -a "$out/inhibitory_reported.log"; keep inhibitory_reported $d ) &
for n in 255 510 1020; do
  ( d=/tmp/followup/size_$n
    timeout ${SWEEP_S:-540} python -m airhockey_jax.sweep +experiment=paper_closest name=size_$n seed=1000 n_seeds=4 \
      "conditions=[speed_0.7-0.9, speed_0.7-1.2, speed_0.7-1.5, speed_0.5-2.0]" chunk_episodes=200 hydra.run.dir=$d \
      compilation_cache_dir=/tmp/followup/cache agent.reservoir.n_neurons=$n \
      agent.readout.learning_rate=$(python -c "print(5e-6 * 1020 / $n)") > "$out/size_$n.log" 2>&1
    echo "size_$n exit $? $(date -u +%T)" | tee -a "$out/size_$n.log"; keep size_$n $d ) &
done
wait
date -u +%T
