"""Brax PPO learns: the tiny MJX pendulum goes from falling to standing its whole episode."""

from __future__ import annotations

import dataclasses

import pytest
from test_brax_ppo import HP, Pendulum

from twowheel.train.agents import brax_ppo

EPISODE = 100  # control steps; an upright pole earns ~1 a step
# 40,960 env steps: 64 envs x unroll 10, 4 epochs of 4 minibatches, evals on 16 envs (~7 s on the
# CPU after its compile). Measured at seeds 0 / 1 / 2 (2026-12-24): the untrained policy's eval
# reward 19.4 / 27.2 / 32.7, the last 99.5 / 99.9 / 99.8; at brax's default 3e-4 learning rate and
# half the steps it does not learn at every seed (23, 41, 27).
LEARNING = dataclasses.replace(
    HP,
    num_timesteps=40_960,
    num_envs=64,
    batch_size=64,
    num_minibatches=4,
    unroll_length=10,
    num_updates_per_batch=4,
    num_evals=3,
    policy_hidden=(32, 32),
    value_hidden=(32, 32),
    num_eval_envs=16,
    learning_rate=3e-3,
)


@pytest.mark.slow
def test_brax_ppo_learns_to_hold_the_pendulum_up() -> None:
    progress: list[dict] = []
    brax_ppo.train(
        Pendulum(), LEARNING, seed=0, episode_length=EPISODE, checkpoint_cb=None, progress_cb=progress.append
    )
    rewards = [p["eval/episode_reward"] for p in progress if not p.get("heartbeat")]
    assert len(rewards) == 3
    assert rewards[0] < 40  # it starts out falling
    assert rewards[-1] > 90 and rewards[-1] - rewards[0] > 50, rewards
