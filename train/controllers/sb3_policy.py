"""An SB3 PPO run's deterministic policy: SB3's own predict."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import PPO
from torch import nn

from twowheel.envs.config import EnvConfig
from twowheel.train.agents import sb3_ppo
from twowheel.train.control.mlp_torch import SB3Actor
from twowheel.train.controllers.base import Controller


class SB3Policy(Controller):
    """An SB3 PPO model's deterministic action (predict clips it to [-1, 1])."""

    def __init__(self, name: str, model: PPO, env: EnvConfig, step: int | None = None) -> None:
        super().__init__(name, "sb3_ppo")
        self.model, self.env, self.step = model, env, step

    def act(self, obs: np.ndarray) -> np.ndarray:
        return sb3_ppo.deterministic_action(self.model, obs)

    def describe(self) -> dict[str, Any]:
        actor = SB3Actor(self.model.policy)
        activations = {type(m).__name__ for m in actor.policy_net.modules()} - {"Linear", "Sequential"}
        network = {"hidden": actor.hidden(), "activation": sorted(activations)}
        return self._description(self.env, network, step=self.step)

    def to_torch(self) -> nn.Module:
        return SB3Actor(self.model.policy)
