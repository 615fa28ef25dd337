#!/usr/bin/env bash
# One GPU call that measures PPO levers (docs/experiments.md): each variant is a fresh process on
# an empty compilation cache running `scripts/bench_mjx.py --ppo CONFIG`, which trains, then times
# the raw physics and the env step at the same batch. A variant is NAME|ENV|OVERRIDES, e.g.
#   bash scripts/gpu_levers.sh configs/balance.yaml "base||" \
#     "autotune0|XLA_FLAGS=--xla_gpu_autotune_level=0|" "epochs2||train.num_updates_per_batch=2"
# ENV and OVERRIDES are space-separated (KEY=VALUE each); every variant gets LEVER_OVERRIDES too.
# $OUT/levers.md collects each variant's rows; $OUT/levers.log holds the whole output.
set -uo pipefail
out=${OUT:-/tmp/out}; mkdir -p "$out"
end=$((SECONDS + ${DEADLINE_S:-560}))
config=$1; shift
source scripts/gpu_setup.sh "$out/levers.log"
export XLA_PYTHON_CLIENT_PREALLOCATE=false MUJOCO_GL=disable PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name --format=csv,noheader > "$out/levers.md" 2>&1
python3 -c "import jax, brax, mujoco; print('jax', jax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__)" \
  >> "$out/levers.md" 2>&1
for variant in "$@"; do
  IFS='|' read -r name env_vars overrides <<< "$variant"
  left=$((end - SECONDS))
  [ "$left" -lt 60 ] && { echo "## $name: skipped, ${left}s left" >> "$out/levers.md"; continue; }
  cache=$(mktemp -d)  # empty: the JIT is a fresh machine's
  echo "=== $name: $env_vars $overrides" >> "$out/levers.log"
  # shellcheck disable=SC2086  # ENV and OVERRIDES are word lists
  env JAX_COMPILATION_CACHE_DIR="$cache" $env_vars timeout "$left" python3 scripts/bench_mjx.py \
    --ppo "$config" ${LEVER_OVERRIDES:-} $overrides >> "$out/levers.log" 2>&1
  echo "=== $name exit $?" >> "$out/levers.log"
  { echo "## $name: $env_vars $overrides"; sed -n "/^=== $name:/,/^=== $name exit/p" "$out/levers.log" | grep '^|'; } \
    >> "$out/levers.md"
done
