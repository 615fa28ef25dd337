# The main job's config: balance with Brax PPO on MJX, sized for a 2-core CPU (BENCHMARKS.md:
# main_job_cpu_wall_seconds); lower train.num_timesteps if a machine is slower.
# It stands still on this budget through three choices (docs/experiments.md E63-E81): many gradient
# steps per sample (8 epochs over minibatches of 64 envs: 64 steps per 10,240 env steps; 4 epochs
# over 256-env minibatches leave it rocking), a critic that sees the true state, and a policy that
# reads its last 4 observations (E85-E86: it recovers the steepest tilts and sways less).
#   twowheel train configs/balance_quick.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: balance
algo: brax_ppo
seed: 0
checkpoint_every: 600_000     # env steps between checkpoints (brax checkpoints at its evals)

# Overrides of the task's default env config (envs/config.py).
env:
  init_pitch_deg: 45.0         # starts up to the sweep's last tilt (from the task's 40, some seeds lose the steepest)

train:
  num_timesteps: 3_000_000     # env steps in total
  num_envs: 256                # parallel MJX envs (what 2 CPU cores can step)
  batch_size: 64               # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 8
  unroll_length: 20            # one update = 64 * 8 * 20 = 10_240 env steps, ~296 updates in all
  num_updates_per_batch: 8     # epochs over each update's samples
  privileged_critic: true      # the value net also sees the true state and the episode's hidden draws
  obs_history: 4               # the policy's input: its last 4 observations, oldest first (80 ms)
  learning_rate: 3.0e-4
  entropy_cost: 1.0e-3
  discounting: 0.97            # per 20 ms control step: a ~0.7 s horizon
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  reward_scaling: 1.0
  normalize_observations: true
  max_grad_norm: 1.0
  policy_hidden: [64, 64, 64]
  value_hidden: [128, 128, 128]
  num_evals: 5                 # progress points (metrics.jsonl lines, checkpoints)
  run_evals: false             # progress from the training episodes: no evaluator to compile (much of the JIT)
  episode_length: 500          # env steps (10 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 2                  # per swept value (CPU-sized; `twowheel eval` for more)
  suite: balance
