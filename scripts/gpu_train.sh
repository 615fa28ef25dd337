#!/usr/bin/env bash
# Trains the shipped policies on the GPU machine (see BENCHMARKS.md): one run per config given,
# each into checkpoints/shipped-<config stem>/, logs and a tarball of the runs into $OUT.
#   bash .whl/install.sh && export PYTHONPATH=/tmp/site:$PWD && bash scripts/gpu_train.sh balance drive
set -uo pipefail
out=${OUT:-/tmp/out}; mkdir -p "$out"
export XLA_PYTHON_CLIENT_PREALLOCATE=false MUJOCO_GL=${MUJOCO_GL:-disable} PYTHONUNBUFFERED=1
export JAX_COMPILATION_CACHE_DIR=/tmp/jax_cache JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$out/gpu.txt" 2>&1
python3 -c "import jax, brax, mujoco; print('jax', jax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__, jax.devices())" >> "$out/gpu.txt" 2>&1
for cfg in "$@"; do
  budget=${BUDGET_S:-280}
  /usr/bin/time -v timeout "$budget" python3 -m train train "configs/$cfg.yaml" --run-dir "checkpoints/shipped-$cfg" \
    > "$out/train_$cfg.log" 2>&1
  echo "exit $?" >> "$out/train_$cfg.log"
done
tar czf "$out/runs.tgz" checkpoints/shipped-* 2>/dev/null
python3 scripts/bench_mjx.py > "$out/bench_mjx.txt" 2>&1
