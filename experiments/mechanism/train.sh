#!/bin/bash
# The regimes at full length on the tuning seeds, one GPU command (repository root, after the
# wheels of experiments/benchmarks/README.md are installed):
#   bash experiments/mechanism/train.sh OUT_DIR NAME [NAME ...]
# Per regime of regimes.sh (its own program, the regimes side by side): the paper's 8 conditions
# x tuning seeds 1000-1003 x 2 rules as lanes, 2000 episodes: Eq. 1 as printed (`eq1`, at the
# regime's step size) and the damped rule with the 10-update warm-up (`damped`, c = 0.98, its
# step scaled alike), then `analysis.mechanism` on Eq. 1's initial readout with the damped
# rule's learned change as the timing direction (MEASURE=0: not here; run it where the copy of
# the finished run, OUT_DIR/NAME/run, lands). Writes OUT_DIR/NAME/{episodes.csv.gz, summary.json,
# run/, mechanism.*} and OUT_DIR/NAME.log.
set -u
cd "$(dirname "$0")/../.."
source experiments/mechanism/regimes.sh
out=$1; shift
mkdir -p "$out"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
one() {  # name scale overrides
  local name=$1 scale=$2 over=$3 d=/tmp/mechanism_runs/$1
  local lr1 lr2
  lr1=$(python -c "print(2.5e-7 * $scale)"); lr2=$(python -c "print(5e-6 * $scale)")
  rm -rf "$d"; mkdir -p "$out/$name"
  timeout ${SWEEP_S:-540} python -m airhockey_jax.sweep +experiment=paper name=mechanism_$name seed=1000 n_seeds=4 \
    n_episodes=${EPISODES:-2000} chunk_episodes=${CHUNK:-200} hydra.run.dir="$d" compilation_cache_dir=/tmp/mechanism_runs/cache \
    "readout_variants=[{name: eq1, readout: {learning_rate: $lr1}}, {name: damped, readout: {mean_direction_damping: 0.98, learning_rate: $lr2, warmup_updates: 10}}]" \
    $over ${EXTRA:-} > "$out/$name.log" 2>&1
  echo "$name training exit $? $(date -u +%T)" | tee -a "$out/$name.log"
  [ -f "$d/episodes.csv" ] && gzip -c "$d/episodes.csv" > "$out/$name/episodes.csv.gz"
  [ -f "$d/summary.json" ] && cp "$d/summary.json" "$out/$name/summary.json"
  # the finished run without its figures and earlier checkpoints: what `analysis.mechanism` reads
  mkdir -p "$out/$name/run/checkpoints"
  cp "$d"/{fingerprint.json,config.yaml,summary.json,COMPLETE} "$out/$name/run/" 2>/dev/null
  last=$(ls "$d/checkpoints" | sort -n | tail -1) && cp -r "$d/checkpoints/$last" "$out/$name/run/checkpoints/"
  if [ "${MEASURE:-1}" = 1 ]; then
    timeout ${MEASURE_S:-540} python -m airhockey_jax.analysis.mechanism "$d" --variant eq1 --direction-variant damped \
      --updates 32 --out "$out/$name" >> "$out/$name.log" 2>&1
    echo "$name measure exit $? $(date -u +%T)" | tee -a "$out/$name.log"
  fi
}
date -u +%T
for r in "${REGIMES[@]}"; do
  IFS='|' read -r name scale over <<< "$r"
  for want in "$@"; do [ "$want" = "$name" ] && one "$name" "$scale" "$over" & done
done
wait
date -u +%T
