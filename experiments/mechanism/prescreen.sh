#!/bin/bash
# Eq. 1's geometry at the untrained start of each regime (regimes.sh), before any training:
# a 2-episode run per regime (tuning seeds 1000-1001, the four encoding ranges, 1020 neurons),
# then `analysis.mechanism` on its initial readout (the u measures; no timing direction yet).
#   bash experiments/mechanism/prescreen.sh [OUT_DIR]      (default outputs/mechanism_prescreen)
set -u
cd "$(dirname "$0")/../.."
source experiments/mechanism/regimes.sh
out=${1:-outputs/mechanism_prescreen}
mkdir -p "$out"
for r in "${REGIMES[@]}"; do
  IFS="|" read -r name _ over <<< "$r"
  python -m airhockey_jax.sweep +experiment=encoding_range seed=1000 n_seeds=2 n_episodes=8 chunk_episodes=8 \
    eval_episodes=1 hydra.run.dir="$out/$name/run" $over > "$out/$name.log" 2>&1 \
  && python -m airhockey_jax.analysis.mechanism "$out/$name/run" --updates 16 --out "$out/$name" >> "$out/$name.log" 2>&1
  echo "== $name ($over)"; grep "rho" "$out/$name.log"
done
