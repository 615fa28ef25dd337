# Balance with stable-baselines3 PPO on the Gymnasium env over C MuJoCo (CPU; BENCHMARKS.md: its speed).
#   twowheel train configs/balance_sb3.yaml [KEY=VALUE ...]
# Every key is checked before anything starts; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: balance
algo: sb3_ppo
seed: 0
checkpoint_every: 200_000     # env steps between checkpoints in <run>/ckpt/

# Overrides of the task's default env config (envs/config.py); {} = the task's defaults.
env: {}

train:
  total_timesteps: 1_000_000   # env steps in total
  n_envs: 8                    # parallel Gymnasium envs
  n_steps: 512                 # per env per rollout: a rollout is 8 * 512 = 4096 steps
  batch_size: 512              # n_steps * n_envs must be a multiple of batch_size
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  net_arch: [64, 64]           # hidden layers of the policy and value nets
  log_every: 10_000            # env steps between metrics.jsonl lines

eval:
  episodes: 2                  # per swept value (CPU-sized; `twowheel eval` for more)
  suite: balance               # balance | drive | terrain | all
