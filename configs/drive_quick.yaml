# Drive with Brax PPO on MJX, sized for a 2-core CPU (BENCHMARKS.md: ppo_drive_cpu_wall_seconds);
# the GPU config is drive.yaml. Lower train.num_timesteps if a machine is slower.
# As the CPU main job (balance_quick.yaml), many gradient steps per sample (8 epochs over 64-env
# minibatches) and a critic that sees the true state: over seeds 0-2 they track speed far better
# than 4 epochs over 256-env minibatches at the same 8M steps (docs/experiments.md E83-E84). No
# observation history: balance_quick's 4 frames track speed better here but yaw rate and height
# worse, at every seed (E89).
#   twowheel train configs/drive_quick.yaml [KEY=VALUE ...]
# Every key is checked before anything compiles; defaults: train/config/__init__.py, `train` train/config/registry.py.
task: drive
algo: brax_ppo
seed: 0
checkpoint_every: 600_000     # env steps between checkpoints (brax checkpoints at its evals)

# Overrides of the task's default env config (envs/config.py, envs/tasks/drive.py).
env:
  reward_scales:
    # 3x the task's 0.5: at 8M steps the default leaves the policy standing taller than
    # commanded (docs/experiments.md E25); the GPU's 100M steps learn the height at 0.5.
    height: 1.5

train:
  num_timesteps: 8_000_000     # env steps in total (4M fall on the ramp: docs/experiments.md E23)
  num_envs: 256                # parallel MJX envs (what 2 CPU cores can step)
  batch_size: 64               # batch_size * num_minibatches must be a multiple of num_envs
  num_minibatches: 8
  unroll_length: 20            # one update = 64 * 8 * 20 = 10_240 env steps, ~783 updates in all
  num_updates_per_batch: 8     # epochs over each update's samples
  privileged_critic: true      # the value net also sees the true state and the episode's hidden draws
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
  num_evals: 10                # progress points (metrics.jsonl lines, checkpoints)
  run_evals: false             # progress from the training episodes: no evaluator to compile (much of the JIT)
  episode_length: 600          # env steps (12 s at 50 Hz)
  action_repeat: 1

eval:
  episodes: 2                  # per swept value (CPU-sized; `twowheel eval` for more)
  suite: drive
