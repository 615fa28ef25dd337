# The main job's config: balance with Brax PPO on MJX, sized to finish on a 2-core CPU in ~10 minutes
# (about a minute of compiling, then 3M env steps); lower train.num_timesteps if a machine is slower.
#   twowheel train configs/balance_quick.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults live in train/config.py.
task: balance
algo: brax_ppo
seed: 0
checkpoint_every: 600_000     # env steps between checkpoints (brax checkpoints at its evals)

# Overrides of the task's default env config (envs/config.py); {} = the task's defaults.
env: {}

train:
  num_timesteps: 3_000_000     # env steps in total
  num_envs: 256                # parallel MJX envs (what 2 CPU cores can step)
  batch_size: 256              # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 8
  unroll_length: 20            # one update = 256 * 8 * 20 = 40_960 env steps, ~73 updates in all
  num_updates_per_batch: 4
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
  run_evals: false             # progress from the training episodes: no evaluator to compile (~1/3 of the JIT)
  episode_length: 500          # env steps (10 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 2                  # per swept value (CPU-sized; `twowheel eval` for more)
  suite: balance
