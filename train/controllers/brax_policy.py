"""A Brax PPO run's deterministic policy: brax's jitted inference on MJX's observation batch."""

from __future__ import annotations

import pickle
from typing import TYPE_CHECKING, Any

import jax.numpy as jnp
import numpy as np

from ...envs.config import EnvConfig
from ...envs.task import ACTIONS
from ..agents import brax_ppo
from ..agents.stack import PolicyStack
from .base import Controller, ControllerError

if TYPE_CHECKING:
    from torch import nn

    from ..config import Config


class BraxPolicy(Controller):
    """tanh(loc) of brax's policy network on numpy params (train.agents.brax_ppo.Params), inside the
    run's policy stack (agents/stack.py): its in-loop law and its last `obs_history` frames."""

    def __init__(
        self, name: str, params: brax_ppo.Params, hp: Any, env: EnvConfig, step: int | None = None
    ) -> None:
        super().__init__(name, "brax_ppo")
        self.params, self.hp, self.env, self.step = params, hp, env, step
        self.stack = PolicyStack.build(env, hp)
        width, stack = np.shape(params["normalizer"]["mean"])[-1], self.stack
        if width != stack.input_size:  # a config.yaml edited after training, say
            frames = f"obs_history={stack.frames} x {stack.frame_size}"
            raise ControllerError(f"{name}: the policy reads {width} inputs, not {frames}")
        self._act = brax_ppo.make_inference_fn(stack.input_size, len(ACTIONS), hp, params)
        self._runner = stack.runner()

    @property
    def frames(self) -> int:
        """The observation frames the policy reads."""
        return self.stack.frames

    @classmethod
    def from_checkpoint(cls, name: str, payload: bytes, cfg: Config, step: int) -> BraxPolicy:
        """The policy of a brax_ppo checkpoint's bytes (pickled numpy params) in a run of `cfg`."""
        return cls(name, pickle.loads(payload), cfg.train, cfg.env, step)

    @classmethod
    def from_result(cls, name: str, result: brax_ppo.TrainResult, cfg: Config) -> BraxPolicy:
        """The policy brax_ppo.train has just returned, its numpy params as they are."""
        return cls(name, result.params, cfg.train, cfg.env, result.step)

    def act(self, obs: np.ndarray) -> np.ndarray:
        seen = self._runner.observe(obs)
        return self._runner.command(np.asarray(self._act(jnp.asarray(seen))))

    def reset(self, batch_size: int) -> None:
        self._runner.reset()

    def describe(self) -> dict[str, Any]:
        network = {
            "hidden": [int(n) for n in self.hp.policy_hidden],
            "activation": "swish",
            "normalize_observations": bool(self.hp.normalize_observations),
        }
        return {**self._description(self.env, network, step=self.step), **self.stack.describe()}

    def to_torch(self) -> nn.Module:
        # lazy: torch loads for export only, not for `twowheel eval RUN_DIR`
        from ..laws.mlp_torch import BraxMLP

        return self.stack.to_torch(BraxMLP(self.params, bool(self.hp.normalize_observations)))
