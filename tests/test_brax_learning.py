"""Brax PPO learns: the tiny MJX pendulum goes from falling to standing its whole episode."""

from __future__ import annotations

import pytest


@pytest.mark.slow
def test_brax_ppo_learns_to_hold_the_pendulum_up(pendulum_run: dict) -> None:
    """conftest.py's pendulum_run: tests/pendulum.py's LEARNING budget (seeds measured there), seed 0."""
    rewards = [p["eval/episode_reward"] for p in pendulum_run["progress"] if not p.get("heartbeat")]
    assert len(rewards) == 3
    assert rewards[0] < 40  # it starts out falling
    assert rewards[-1] > 90 and rewards[-1] - rewards[0] > 50, rewards
