"""Tiny training budgets shared by the tests that launch `twowheel train` (seconds, not minutes)."""

BRAX = [  # overrides of configs/balance_quick.yaml
    "train.num_timesteps=2048",
    "train.num_envs=16",
    "train.batch_size=16",
    "train.num_minibatches=4",
    "train.unroll_length=8",
    "train.num_evals=2",
    "train.episode_length=64",
    "train.policy_hidden=[16,16]",
    "train.value_hidden=[16,16]",
    "eval.episodes=1",
]
SB3_STEPPING = [  # overrides of configs/balance_sb3.yaml: short rollouts, for runs that get interrupted
    "train.n_envs=2",
    "train.n_steps=64",
    "train.batch_size=64",
    "train.log_every=128",
    "train.net_arch=[16,16]",
    "eval.episodes=1",
]
