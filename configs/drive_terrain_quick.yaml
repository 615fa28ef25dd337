# Drive over terrain (side slopes, ramps, bumps) with Brax PPO on MJX, sized for a 2-core CPU;
# the GPU config is drive_terrain.yaml.
#   twowheel train configs/drive_terrain_quick.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: drive
algo: brax_ppo
seed: 0
checkpoint_every: 600_000     # env steps between checkpoints (brax checkpoints at its evals)

# Overrides of the task's default env config (envs/config.py): terrain on (envs/terrain.py).
env:
  slope_deg: 15.0              # slope U(0, 15 deg) towards a random heading per episode
  bumps: 4                     # a washboard of capsules 1.5 m apart, U(0, 4 cm) high
  bump_height: 0.04

train:
  num_timesteps: 4_000_000     # env steps in total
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
  run_evals: false             # progress from the training episodes: no evaluator to compile (much of the JIT)
  episode_length: 600          # env steps (12 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 2                  # per swept value (CPU-sized; `twowheel eval` for more)
  suite: terrain
