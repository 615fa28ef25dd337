# Fully resolved config written by `twowheel train`; `twowheel train <this file>` reruns it.
task: drive
algo: brax_ppo
seed: 2
env:
  ctrl_dt: 0.02
  solver_iterations: 3
  solver_ls_iterations: 4
  episode_s: 12.0
  init_pitch_deg: 10.0
  init_pitch_rate: 1.0
  init_speed: 0.3
  init_yaw_rate: 0.5
  leg_range: [0.02, 0.14]
  fall_deg: 50.0
  command_speed: 1.0
  command_yaw_rate: 1.5
  command_still_prob: 0.2
  command_resample_s: 4.0
  reference_leash: [0.25, 3.141592653589793]
  tracking_width: [0.25, 0.25]
  position_width: 0.1
  push_interval_s: 3.0
  push_speed: 0.4
  latency_substeps_max: 4
  obs_noise:
    gravity: 0.02
    gyro: 0.05
    wheel_speed: 0.2
    leg_pos: 0.01
    leg_vel: 0.02
    pos_error: 0.01
    heading_error: 0.01
  randomize: true
  mass_scale: 0.15
  com_shift: 0.02
  friction: [0.4, 1.2]
  motor_strength: [0.7, 1.1]
  leg_stiffness: [0.8, 1.2]
  leg_force: [1.0, 1.0]
  obs_noise_scale: [1.0, 2.0]
  gyro_bias: 0.05
  slope_deg: 15.0
  bumps: 4
  bump_height: 0.04
  bump_spacing: 1.5
  reward_scales:
    alive: 1.0
    speed: 1.5
    yaw_rate: 0.75
    position: 0.0
    heading: 0.2
    height: 0.5
    pitch: 1.0
    pitch_rate: 0.05
    roll: 5.0
    slip: 1.0
    torque: 0.05
    action_rate: 0.1
    fall: 10.0
train:
  num_timesteps: 80000000
  num_envs: 8192
  batch_size: 1024
  num_minibatches: 16
  unroll_length: 20
  num_updates_per_batch: 4
  learning_rate: 0.0003
  entropy_cost: 0.001
  discounting: 0.97
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  reward_scaling: 1.0
  normalize_observations: true
  max_grad_norm: 1.0
  policy_hidden: [128, 128, 128, 128]
  value_hidden: [256, 256, 256, 256, 256]
  num_evals: 12
  run_evals: false
  num_eval_envs: 128
  privileged_critic: false
  obs_history: 1
  estimate_obs: true
  residual_scale: 0.1
  in_loop_law: lqr
  episode_length: 600
  action_repeat: 1
eval:
  episodes: 1
  suite: terrain
  sim: mujoco
checkpoint_every: 5000000
keep_checkpoints: 3
