"""An SB3 PPO run's deterministic policy: SB3's own predict."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3 import PPO
from torch import nn

from ...envs.config import EnvConfig
from ..agents import sb3_ppo
from ..agents.stack import PolicyStack
from ..laws.mlp_torch import SB3Actor
from .base import Controller

if TYPE_CHECKING:
    from ..config import Config


class SB3Policy(Controller):
    """An SB3 PPO model's deterministic action (predict clips it to [-1, 1]), inside the policy stack it
    trained in (agents/stack.py: `hp`'s estimate_obs, residual_scale)."""

    def __init__(self, name: str, model: PPO, env: EnvConfig, hp: Any, step: int | None = None) -> None:
        super().__init__(name, "sb3_ppo")
        self.model, self.env, self.step = model, env, step
        self.stack = PolicyStack.build(env, hp)
        self._runner = self.stack.runner()

    @classmethod
    def from_checkpoint(cls, name: str, payload: bytes, cfg: Config, step: int) -> SB3Policy:
        """The policy of an sb3_ppo checkpoint's bytes (PPO.save's zip) in a run of `cfg`."""
        return cls(name, sb3_ppo.load_policy(payload), cfg.env, cfg.train, step)

    @classmethod
    def from_result(cls, name: str, result: sb3_ppo.TrainResult, cfg: Config) -> SB3Policy:
        """The policy sb3_ppo.train has just returned: its PPO model as it is."""
        return cls(name, result.model, cfg.env, cfg.train, result.step)

    def act(self, obs: np.ndarray) -> np.ndarray:
        seen = self._runner.observe(obs)
        return self._runner.command(sb3_ppo.deterministic_action(self.model, seen))

    def reset(self, batch_size: int) -> None:
        self._runner.reset()

    def describe(self) -> dict[str, Any]:
        actor = SB3Actor(self.model.policy)
        activations = {type(m).__name__ for m in actor.policy_net.modules()} - {"Linear", "Sequential"}
        network = {"hidden": actor.hidden(), "activation": sorted(activations)}
        return {**self._description(self.env, network, step=self.step), **self.stack.describe()}

    def to_torch(self) -> nn.Module:
        return self.stack.to_torch(SB3Actor(self.model.policy))
