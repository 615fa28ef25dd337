# Balance with Brax PPO on MJX for a robot that differs from its model: plain PPO (no in-loop law)
# trained with domain randomization widened to what a real robot brings (docs/robust.md). Sized
# for one GPU, as configs/balance.yaml, whose residual design is more precise on the nominal plant.
#   twowheel train configs/balance_robust.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: balance          # envs/tasks/balance.py: stand up from a tilt, hold position and heading, take pushes
algo: brax_ppo
seed: 0
checkpoint_every: 5_000_000   # env steps between checkpoints in <run>/ckpt/ (taken at brax's evals)

env:
  init_pitch_deg: 45.0         # the tilt sweep's last step
  latency_substeps_max: 4      # actuation latency up to one control period (4 physics steps, 20 ms)
  friction: [0.4, 1.2]         # from a dusty floor to rubber on concrete
  motor_strength: [0.7, 1.1]   # wheel motors from worn or hot to above their rating
  obs_noise_scale: [1.0, 2.0]  # sensor noise up to twice the nominal
  gyro_bias: 0.05              # a constant gyro bias per axis, U(-0.05, 0.05) rad/s per episode

train:
  num_timesteps: 50_000_000    # env steps in total
  num_envs: 16384              # parallel MJX envs
  batch_size: 1024             # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 16
  unroll_length: 20            # env steps per rollout
  num_updates_per_batch: 4
  privileged_critic: true      # the value net sees the true state and the episode's hidden draws
  obs_history: 4               # the policy reads its last 4 observations
  estimate_obs: false          # no Kalman estimate in view: the policy does its own filtering
  residual_scale: 0.0          # plain PPO: a residual on lqr-planar learns to drive slip and
                               # jitter under this randomization (docs/experiments.md E143-E144)
  learning_rate: 3.0e-4
  entropy_cost: 1.0e-3
  discounting: 0.97            # per 20 ms control step: a ~0.7 s horizon
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  reward_scaling: 1.0
  normalize_observations: true
  max_grad_norm: 1.0
  policy_hidden: [128, 128, 128, 128]
  value_hidden: [256, 256, 256, 256, 256]
  num_evals: 25                # progress points (metrics.jsonl lines, checkpoints)
  run_evals: false             # progress from the training episodes: no evaluator to compile
  episode_length: 500          # env steps (10 s at 50 Hz)
  action_repeat: 1

eval:                          # run after training: twowheel eval <run> lqr
  episodes: 8                  # per scenario
  suite: balance               # balance | drive | terrain | all (the robust suite: twowheel eval --suite robust)
