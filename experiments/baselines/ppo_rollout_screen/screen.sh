#!/bin/bash
# PPO's rollout size on the tuning seeds (1000-1003), the paper's 8 conditions, 2000 episodes,
# one run per setting (the rollout's shapes are static), on the CPU:
#   bash experiments/baselines/ppo_rollout_screen/screen.sh OUT_DIR
# Writes OUT_DIR/envs_<N>/{episodes.csv.gz, summary.json, fig2c_learning_curves.png} and OUT_DIR/envs_<N>.log.
set -u
cd "$(dirname "$0")/../../.."
out=$1; mkdir -p "$out"
for n in ${ENVS:-8 16 64}; do
  d=/tmp/ppo_screen/envs_$n; rm -rf "$d"
  python -m airhockey_jax.baselines.ppo +experiment=paper seed=1000 n_seeds=4 n_episodes=${EPISODES:-2000} \
    ppo.num_envs=$n hydra.run.dir="$d" > "$out/envs_$n.log" 2>&1
  echo "envs_$n exit $? $(date -u +%T)" | tee -a "$out/envs_$n.log"
  mkdir -p "$out/envs_$n"
  gzip -c "$d/episodes.csv" > "$out/envs_$n/episodes.csv.gz" && cp "$d/summary.json" "$d/fig2c_learning_curves.png" "$out/envs_$n/"
done
