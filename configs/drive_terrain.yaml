# Drive over terrain (side slopes, ramps, bumps) with Brax PPO on MJX, sized for one GPU. A
# residual on `lqr` (its legs level the body) with its estimate in view: it tracks near `lqr` and
# far better than the CPU's plain PPO, and rolls on the side slopes far less than on `lqr-planar`
# (docs/in_loop.md has the figures, seeds 0-2).
#   twowheel train configs/drive_terrain.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: drive            # envs/tasks/drive.py: commands resampled every few seconds, a fifth say "stand still"
algo: brax_ppo
seed: 0
checkpoint_every: 5_000_000   # env steps between checkpoints in <run>/ckpt/ (taken at brax's evals)

# Overrides of the task's default env config (envs/tasks/drive.py): terrain on (envs/terrain.py).
env:
  slope_deg: 15.0              # slope U(0, 15 deg) towards a random heading per episode
  bumps: 4                     # a washboard of capsules 1.5 m apart, U(0, 4 cm) high
  bump_height: 0.04

train:
  num_timesteps: 80_000_000    # env steps in total: tracking takes longer to learn than standing
  num_envs: 8192               # parallel MJX envs
  batch_size: 1024             # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 16
  unroll_length: 20            # one update = 1024 * 16 * 20 = 327_680 env steps
  num_updates_per_batch: 4
  learning_rate: 3.0e-4
  entropy_cost: 1.0e-3
  discounting: 0.97
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  reward_scaling: 1.0
  normalize_observations: true
  max_grad_norm: 1.0
  policy_hidden: [128, 128, 128, 128]
  value_hidden: [256, 256, 256, 256, 256]
  num_evals: 12                # progress points (metrics.jsonl lines, checkpoints)
  run_evals: false             # progress from the training episodes: no evaluator to compile (much of the JIT)
  estimate_obs: true           # the policy also sees the Kalman estimate (docs/in_loop.md)
  residual_scale: 0.3          # residual PPO: the env gets clip(lqr + 0.3 * policy); untrained, it is lqr
  in_loop_law: lqr             # the full model's: its legs hold roll (lqr-planar's leave it to the policy)
  episode_length: 600          # env steps (12 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 16                 # per scenario
  suite: terrain               # balance | drive | terrain | all
