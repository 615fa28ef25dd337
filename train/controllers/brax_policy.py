"""A Brax PPO run's deterministic policy: brax's jitted inference on MJX's observation batch."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import jax.numpy as jnp
import numpy as np

from twowheel.envs.config import EnvConfig
from twowheel.envs.task import ACTIONS, OBS_SIZE
from twowheel.train import brax_ppo
from twowheel.train.controllers.base import Controller

if TYPE_CHECKING:
    from torch import nn


class BraxPolicy(Controller):
    """tanh(loc) of brax's policy network on numpy params (train.brax_ppo.Params)."""

    def __init__(
        self, name: str, params: brax_ppo.Params, hp: Any, env: EnvConfig, step: int | None = None
    ) -> None:
        super().__init__(name, "brax_ppo")
        self.params, self.hp, self.env, self.step = params, hp, env, step
        self._act = brax_ppo.make_inference_fn(OBS_SIZE, len(ACTIONS), hp, params)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self._act(jnp.asarray(obs, jnp.float32)))

    def describe(self) -> dict[str, Any]:
        network = {
            "hidden": [int(n) for n in self.hp.policy_hidden],
            "activation": "swish",
            "normalize_observations": bool(self.hp.normalize_observations),
        }
        return self._description(self.env, network, step=self.step)

    def to_torch(self) -> nn.Module:
        # lazy: torch loads for export only, not for `twowheel eval RUN_DIR`
        from twowheel.train.mlp_torch import BraxMLP

        return BraxMLP(self.params, bool(self.hp.normalize_observations))
