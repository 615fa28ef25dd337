"""Tiny training budgets shared by the tests that launch `twowheel train` (seconds, not minutes)."""

# The final report of a tiny run: one episode per swept value on C MuJoCo (no MJX eval to compile),
# of the drive suite (5 episodes of 10 s; the balance suite's 26, one of them 30 s, take 3x the steps).
# metrics.jsonl keys that are the clock's, not the training's: two runs of one seed differ in these alone
TIMING = {"wall_time", "wall_s", "steps_per_s", "compile_s", "train_jit_s", "step_compile_s", "train_s"}
EVAL = ["eval.episodes=1", "eval.sim=mujoco", "eval.suite=drive"]
BRAX = [  # overrides of configs/balance_quick.yaml: two epochs of 4 updates of 512 env steps
    "train.num_timesteps=4096",
    "train.num_envs=16",
    "train.batch_size=16",
    "train.num_minibatches=4",
    "train.unroll_length=8",
    "train.num_evals=3",  # two checkpoints: conftest.py's poisoned_brax_run spoils the second
    "train.episode_length=64",
    "train.policy_hidden=[16,16]",
    "train.value_hidden=[16,16]",
    *EVAL,
]
SB3_STEPPING = [  # overrides of configs/balance_sb3.yaml: short rollouts, for runs that get interrupted
    "train.n_envs=2",
    "train.n_steps=64",
    "train.batch_size=64",
    "train.log_every=128",
    "train.net_arch=[16,16]",
    *EVAL,
]
SB3_CHECKPOINTED = [  # configs/balance_sb3.yaml for 512 env steps, a checkpoint every 128 (3 kept)
    *SB3_STEPPING,
    "train.total_timesteps=512",
    "checkpoint_every=128",
]


def train_sb3_run(run_dir) -> None:
    """Train the SB3_CHECKPOINTED run into `run_dir` in this process, without the final export and eval."""
    import pytest

    from twowheel.train import cli, launch

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(launch, "finish", lambda run, result: None)
        args = ["train", "configs/balance_sb3.yaml", *SB3_CHECKPOINTED, "--run-dir", str(run_dir)]
        assert cli.main(args) == 0
