"""agents/stack.PolicyStack: one reading of the config sizes every consumer of the policy stack alike."""

import dataclasses

import numpy as np
import pytest
import torch

from twowheel import envs
from twowheel.envs import default_config
from twowheel.envs.task import OBS_SIZE
from twowheel.envs.transition import PRIVILEGED_SIZE
from twowheel.train.agents import sb3_ppo
from twowheel.train.agents.stack import PolicyStack, frame_size
from twowheel.train.config import SB3PPO, BraxPPO
from twowheel.train.laws.in_loop import ESTIMATE_SIZE

FULL = BraxPPO(obs_history=3, estimate_obs=True, residual_scale=0.3, privileged_critic=True)


def test_the_mjx_env_the_export_and_the_runner_take_the_stacks_widths():
    cfg = default_config("balance")
    stack = PolicyStack.build(cfg, FULL)
    assert stack.frame_size == frame_size(FULL) == OBS_SIZE + ESTIMATE_SIZE
    assert stack.input_size == 3 * stack.frame_size
    env = stack.wrap_mjx(envs.make(cfg))
    assert env.observation_size == {"state": (stack.input_size,), "privileged_state": (PRIVILEGED_SIZE,)}
    module = stack.to_torch(torch.nn.Linear(stack.input_size, 4))
    obs = torch.zeros(2, OBS_SIZE)
    action, state = module(obs, torch.zeros(2, stack.state_size))
    assert action.shape == (2, 4) and state.shape == (2, stack.state_size)
    runner = stack.runner()
    assert runner.observe(np.zeros((2, OBS_SIZE))).shape == (2, stack.input_size)
    assert runner.command(np.zeros((2, 4), np.float32)).shape == (2, 4)
    in_loop = stack.loop.describe()
    assert stack.describe() == {"state_size": stack.state_size, "in_loop": in_loop, "obs_history": 3}


def test_the_vec_env_takes_the_in_loop_law_and_refuses_what_it_cannot_train():
    cfg = default_config("balance")
    hp = dataclasses.replace(SB3PPO(), estimate_obs=True)
    venv = sb3_ppo.make_vec_env(cfg, 2, PolicyStack.build(cfg, hp))
    assert venv.observation_space.shape == (PolicyStack.build(cfg, hp).input_size,)
    with pytest.raises(NotImplementedError, match="history"):
        sb3_ppo.make_vec_env(cfg, 2, PolicyStack.build(cfg, FULL))


def test_a_plain_policy_has_an_empty_stack():
    stack = PolicyStack.build(default_config("balance"), BraxPPO())
    assert (stack.loop, stack.frames, stack.privileged, stack.state_size) == (None, 1, False, 0)
    net = torch.nn.Linear(OBS_SIZE, 4)
    assert stack.to_torch(net) is net and stack.describe() == {"state_size": 0}
