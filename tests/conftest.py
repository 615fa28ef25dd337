"""Shared fixtures: compiled MJX functions are built once per test run (compiles cost 10-60 s)."""

import os

import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def spec():
    """The balance task's spec on the shipped model (test_export, test_policy_file)."""
    from twowheel.envs import default_config
    from twowheel.envs.robot import load_model
    from twowheel.envs.task import TaskSpec

    return TaskSpec.build(default_config("balance"), load_model())


@pytest.fixture(scope="module")
def meta(spec) -> dict:
    """An exported brax_ppo policy's metadata on that spec."""
    from twowheel.envs import default_config
    from twowheel.train.runs import policy_file

    return policy_file.make_meta(spec, ctrl_dt=default_config("balance").ctrl_dt, kind="brax_ppo")
