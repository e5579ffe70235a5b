#!/bin/bash
# The training loop's two GPU levers of experiments/benchmarks/README.md, in one command (repository root):
#   BASE_TREE=outputs/base bash experiments/benchmarks/gpu_loop.sh [OUT_DIR]   (default: outputs/gpu_loop)
# 1. with BASE_TREE (another commit's airhockey_jax/ and conf/, e.g. `git archive a9fb1c8 airhockey_jax
#    conf | tar -x -C outputs/base`), `benchmarks agent` at LANES (default "1024 8192 16384") from that
#    tree and from this one, in turn: the auto-reset loop's one predicate side by side (base.txt);
# 2. `benchmarks agent` at CB_LANES (default "160 8192") with XLA's default command buffers, then with
#    the loop as one CUDA graph (`--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL`), in turn
#    (command_buffers.txt);
# 3. a training chunk's GPU time by kernel at PROFILE_LANES (default "8192 160"), command buffers off
#    (`profile_chunk.py`: profile_<lanes>.txt).
# STEP_TIMEOUT_S (default: none) caps each run. Everything lands in OUT_DIR.
set -u
out=${1:-outputs/gpu_loop}
mkdir -p "$out"
cap=()
[ -n "${STEP_TIMEOUT_S:-}" ] && cap=(timeout "$STEP_TIMEOUT_S")
export PYTHONUNBUFFERED=1
agent() { "${cap[@]}" python -m airhockey_jax.benchmarks agent --updates 4 --no-baselines --lanes "$@" 2>&1 \
  | grep --line-buffered -v "^I0000\|^W0000"; }
{
  date -u
  python -c "import jax; print('jax', jax.__version__, jax.devices())"
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
  git rev-parse --short HEAD 2>/dev/null || true
} 2>&1 | tee "$out/machine.txt"

if [ -n "${BASE_TREE:-}" ]; then
  for tree in "$BASE_TREE" .; do
    echo "## tree=$tree"
    (cd "$tree" && PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" agent ${LANES:-1024 8192 16384})
  done 2>&1 | tee "$out/base.txt"
fi

for cb in "" "--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL"; do
  flags=$(echo "${XLA_FLAGS:-} $cb" | xargs)  # XLA refuses a value of only spaces
  echo "## XLA_FLAGS=$flags"
  XLA_FLAGS="$flags" agent ${CB_LANES:-160 8192}
done 2>&1 | tee "$out/command_buffers.txt"

for lanes in ${PROFILE_LANES:-8192 160}; do
  XLA_FLAGS=$(echo "${XLA_FLAGS:-} --xla_gpu_enable_command_buffer=" | xargs) "${cap[@]}" python experiments/benchmarks/profile_chunk.py \
    --lanes "$lanes" --neurons 1020 --top 25 > "$out/profile_$lanes.txt" 2>&1
done
