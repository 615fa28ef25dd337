#!/usr/bin/env bash
# One GPU call that trains several runs at once on the one card (each a process with its own share
# of the GPU: policy figures, not timings), each ending on a 1-episode C MuJoCo report; the
# 16-episode reports are made afterwards on a CPU (`twowheel eval RUN --sim mujoco --episodes 16`).
# $OUT/runs.tgz holds every run (its newest checkpoint only) and its log; $OUT/status.txt the card,
# each run's exit status and time.
#   bash scripts/gpu_side_by_side.sh TRAIN_S "NAME|CONFIG|OVERRIDES" ...
#   e.g. bash scripts/gpu_side_by_side.sh 480 "balance-s1|balance|seed=1" "drive-s1|drive|seed=1"
# TRAIN_S cuts each training (it checkpoints first, as Ctrl-C does); CONFIG is a configs/ name.
set -uo pipefail
out=${OUT:-/tmp/out}; mkdir -p "$out"
train_s=$1; shift
source scripts/gpu_setup.sh "$out/setup.log"
export XLA_PYTHON_CLIENT_PREALLOCATE=false MUJOCO_GL=${MUJOCO_GL:-disable} PYTHONUNBUFFERED=1
export JAX_COMPILATION_CACHE_DIR=/tmp/jax_cache
nvidia-smi --query-gpu=name --format=csv,noheader > "$out/status.txt" 2>&1
mkdir -p /tmp/runs
for spec in "$@"; do
  IFS='|' read -r name cfg overrides <<< "$spec"
  # shellcheck disable=SC2086  # overrides is a word list
  ( timeout -k 30 "$train_s" python3 -m twowheel train "configs/$cfg.yaml" $overrides eval.sim=mujoco \
      eval.episodes=1 --run-dir "/tmp/runs/$name" > "/tmp/runs/$name.log" 2>&1
    echo "$name exit $? at ${SECONDS}s" >> "$out/status.txt" ) &
  sleep 5  # the compiles start apart
done
wait
for run in /tmp/runs/*/; do  # the newest checkpoint comes back
  ls -d "$run"ckpt/* 2>/dev/null | sort | head -n -1 | xargs -r rm -rf
done
tar czf "$out/runs.tgz" -C /tmp runs
