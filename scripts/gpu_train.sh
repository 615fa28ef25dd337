#!/usr/bin/env bash
# One call on a GPU machine (see BENCHMARKS.md): trains each config given into a fresh run that
# replaces checkpoints/shipped-<config>/ when it finishes (scripts/train_ship.sh; every eval's
# checkpoint kept), and runs its time-to-LQR-parity
# benchmark, then the throughput benchmarks; logs, GPU memory samples and a tarball of each run
# land in $OUT, and $OUT/BENCHMARKS.md is the repo's with the throughput rows recorded
# (scripts/bench_record.py). Every stage is cut to what is left of DEADLINE_S (one call: 600 s).
#   bash scripts/gpu_train.sh balance drive
# It installs the carried wheels (.whl/, scripts/gpu_setup.sh) into /tmp/site first.
# Write nothing else to $OUT: the device returns at most 8 files, and a 9th would push out one of
# these.
# Env: DEADLINE_S, BUDGET_S (per training), OVERRIDES (KEY=VALUE ... for every training),
# SEEDS (more seeds of each config, trained side by side after
# the timed runs, into $OUT/seeds.tgz), EVAL_RUNS (run dirs to report on), BENCH_BATCHES,
# MEM_ENVS (batch sizes for one balance training update each, to measure peak GPU memory).
set -uo pipefail
out=${OUT:-/tmp/out}; mkdir -p "$out"
end=$((SECONDS + ${DEADLINE_S:-560}))
source scripts/gpu_setup.sh "$out/train.log"
overrides=${OVERRIDES:-}  # word list, as the train command takes them
left() { local l=$((end - SECONDS)); echo $((l < $1 ? (l > 0 ? l : 1) : $1)); }
export XLA_PYTHON_CLIENT_PREALLOCATE=false MUJOCO_GL=${MUJOCO_GL:-disable} PYTHONUNBUFFERED=1
export JAX_COMPILATION_CACHE_DIR=/tmp/jax_cache JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$out/gpu.txt" 2>&1
python3 -c "import jax, brax, mujoco; print('jax', jax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__, jax.devices())" >> "$out/gpu.txt" 2>&1
nvidia-smi --query-gpu=timestamp,memory.used --format=csv,noheader -lms 500 > "$out/gpu_mem.csv" 2>&1 &
sampler=$!
for cfg in "$@"; do  # one log for all trainings, one for all parity tables: 8 files come back at most
  echo "=== $cfg" >> "$out/train.log"
  # a fresh run that replaces shipped-$cfg only if it finishes; its last line names where it is
  # shellcheck disable=SC2086  # OVERRIDES is a word list
  TIMEOUT_S=$(left "${BUDGET_S:-400}") /usr/bin/time -v bash scripts/train_ship.sh "configs/$cfg.yaml" \
    "checkpoints/shipped-$cfg" keep_checkpoints=100 $overrides 2>> "$out/train.log" \
    | tee "/tmp/ship_$cfg.out" >> "$out/train.log"
  rc=$?  # pipefail: train_ship's status
  run=$(tail -n 1 "/tmp/ship_$cfg.out")
  echo "=== $cfg exit $rc" >> "$out/train.log"
  old=$(ls -d "$run"/ckpt/[0-9]* 2>/dev/null | sort | head -n -1)  # the newest checkpoint comes back
  tar czf "$out/run_$cfg.tgz" $(printf -- '--exclude=%s ' $old) "$run"
  [ "$rc" -eq 0 ] || continue  # an unfinished run has no figures to measure
  echo "=== $cfg" >> "$out/parity.txt"  # right away: a later stage cut by the deadline keeps it
  timeout "$(left 120)" python3 scripts/bench_parity.py "$run" >> "$out/parity.txt" 2>&1
done
kill "$sampler"
if [ -n "${SEEDS:-}" ]; then  # more training seeds of each config, all at once: policy figures, not timings
  mkdir -p /tmp/seeds
  t=$(($(left 400) - 90))  # the throughput benchmark below keeps its 90 s
  for cfg in "$@"; do
    for s in $SEEDS; do
      timeout -k 30 "$((t > 1 ? t : 1))" python3 -m twowheel train "configs/$cfg.yaml" $overrides seed="$s" eval.episodes=1 \
        --run-dir "/tmp/seeds/$cfg-seed$s" > "/tmp/seeds/$cfg-seed$s.log" 2>&1 &
    done
  done
  wait
  tar czf "$out/seeds.tgz" --exclude=tensorboard -C /tmp seeds  # each run's newest checkpoint and log
fi
for run in ${EVAL_RUNS:-}; do  # full reports of runs trained earlier, computed here on the GPU
  name=eval_$(basename "$run")  # tarred: the device returns only a few files
  timeout "$(left 200)" python3 -m twowheel eval "$run" lqr --episodes 16 --out "/tmp/$name" > "$out/$name.log" 2>&1
  tar czf "$out/$name.tgz" -C /tmp "$name"
done
for n in ${MEM_ENVS:-}; do  # peak memory of PPO at n envs: one update, no evals, a 1-episode report
  echo "# MEM_ENVS=$n" >> "$out/gpu_mem.csv"  # its samples follow (the device returns only 8 files)
  nvidia-smi --query-gpu=timestamp,memory.used --format=csv,noheader -lms 200 >> "$out/gpu_mem.csv" 2>&1 &
  sampler=$!
  timeout "$(left 150)" python3 -m twowheel train configs/balance.yaml train.num_envs="$n" \
    train.batch_size=$((n / 16)) train.num_timesteps=$((n * 20)) train.num_evals=2 eval.episodes=1 \
    --run-dir "/tmp/mem_$n" >> "$out/mem.log" 2>&1
  echo "MEM_ENVS=$n exit $?" >> "$out/mem.log"
  kill "$sampler"
done
cp BENCHMARKS.md "$out/BENCHMARKS.md"  # comes back with the GPU's rows, card and versions in it
timeout "$(left 90)" python3 scripts/bench_record.py --file "$out/BENCHMARKS.md" -- \
  python3 scripts/bench_mjx.py ${BENCH_BATCHES:-4096 32768} >> "$out/train.log" 2>&1
