# Drive with Brax PPO on MJX, sized for one GPU: track commanded speed, yaw rate and height. A
# residual on `lqr` (its legs hold roll and height) with its estimate in view: speed RMSE 0.108 /
# 0.060 / 0.020 / 0.066 m/s on the four tracking scenarios, median of seeds 0-2 (on `lqr-planar`:
# 0.111 / 0.059 / 0.030 / 0.068 and 0.6-3.1 deg of roll; plain PPO 0.130 / 0.096 / 0.063 / 0.108;
# lqr 0.105 / 0.070 / 0.018 / 0.064; docs/in_loop.md).
#   twowheel train configs/drive.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults live in train/config.py.
task: drive            # envs/tasks/drive.py: commands resampled every few seconds, a fifth say "stand still"
algo: brax_ppo
seed: 0
checkpoint_every: 5_000_000   # env steps between checkpoints in <run>/ckpt/ (taken at brax's evals)

# Overrides of the task's default env config (envs/tasks/drive.py); {} = the task's defaults.
env: {}

train:
  num_timesteps: 100_000_000   # env steps in total (H200: 105.8M in 171 s from launch to the last)
  num_envs: 16384              # parallel MJX envs: 1.4x the env steps/s of 8192 on an H100
  batch_size: 1024             # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 16
  unroll_length: 20            # one update = 1024 * 16 * 20 = 327_680 env steps, one unroll per env
  num_updates_per_batch: 4
  learning_rate: 3.0e-4
  entropy_cost: 1.0e-3
  discounting: 0.97            # 0.99 tracks worse on CPU and GPU (docs/experiments.md E11, E12)
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  reward_scaling: 1.0
  normalize_observations: true
  max_grad_norm: 1.0
  policy_hidden: [128, 128, 128, 128]
  value_hidden: [256, 256, 256, 256, 256]
  num_evals: 20                # progress points (metrics.jsonl lines, checkpoints)
  run_evals: false             # progress from the training episodes: no evaluator to compile (~1/3 of the JIT)
  estimate_obs: true           # the policy also sees the Kalman estimate (docs/in_loop.md)
  residual_scale: 0.3          # residual PPO: the env gets clip(lqr + 0.3 * policy); untrained, it is lqr
  in_loop_law: lqr             # the full model's: its legs hold roll (lqr-planar's leave it to the policy)
  episode_length: 600          # env steps (12 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 16                 # per scenario
  suite: drive                 # balance | drive | all
