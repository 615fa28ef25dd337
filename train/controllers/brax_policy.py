"""A Brax PPO run's deterministic policy: brax's jitted inference on MJX's observation batch."""

from __future__ import annotations

import pickle
from typing import TYPE_CHECKING, Any

import jax.numpy as jnp
import numpy as np

from ...envs.config import EnvConfig
from ...envs.task import ACTIONS, OBS_SIZE
from ..agents import brax_ppo
from ..control.in_loop import InLoop, Looped
from .base import Controller, ControllerError

if TYPE_CHECKING:
    from torch import nn

    from ..config import Config


class BraxPolicy(Controller):
    """tanh(loc) of brax's policy network on numpy params (train.agents.brax_ppo.Params).

    A run with `obs_history` > 1 acts on its last frames, oldest first, kept here per episode as
    envs.wrappers.ObsHistory keeps them in training: `reset(B)`, or a batch of another size, fills
    every frame with the next observation.
    """

    def __init__(
        self, name: str, params: brax_ppo.Params, hp: Any, env: EnvConfig, step: int | None = None
    ) -> None:
        super().__init__(name, "brax_ppo")
        self.params, self.hp, self.env, self.step = params, hp, env, step
        self.frames = int(hp.obs_history)
        self.loop = InLoop.build(env, hp)  # a classical law in the loop: estimate_obs, residual_scale
        self.frame_size = OBS_SIZE + (self.loop.extra_obs if self.loop else 0)
        width = np.shape(params["normalizer"]["mean"])[-1]
        if width != self.frames * self.frame_size:  # a config.yaml edited after training, say
            raise ControllerError(
                f"{name}: the policy reads {width} inputs, not obs_history={self.frames} x {self.frame_size}"
            )
        self._act = brax_ppo.make_inference_fn(self.frames * self.frame_size, len(ACTIONS), hp, params)
        self._history: np.ndarray | None = None  # [B, frames, frame_size], oldest first
        self._looped = Looped(self.loop) if self.loop is not None else None

    @classmethod
    def from_checkpoint(cls, name: str, payload: bytes, cfg: Config, step: int) -> BraxPolicy:
        """The policy of a brax_ppo checkpoint's bytes (pickled numpy params) in a run of `cfg`."""
        return cls(name, pickle.loads(payload), cfg.train, cfg.env, step)

    @classmethod
    def from_result(cls, name: str, result: brax_ppo.TrainResult, cfg: Config) -> BraxPolicy:
        """The policy brax_ppo.train has just returned, its numpy params as they are."""
        return cls(name, result.params, cfg.train, cfg.env, result.step)

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if self._looped is not None:
            obs = self._looped.observe(obs)
        if self.frames > 1:
            if self._history is None or self._history.shape[0] != obs.shape[0]:
                self._history = np.repeat(obs[:, None], self.frames, axis=1)
            else:
                self._history = np.concatenate([self._history[:, 1:], obs[:, None]], axis=1)
            obs = self._history.reshape(obs.shape[0], -1)
        action = np.asarray(self._act(jnp.asarray(obs)))
        return action if self._looped is None else self._looped.command(action)

    def reset(self, batch_size: int) -> None:
        self._history = None
        if self._looped is not None:
            self._looped.reset()

    def describe(self) -> dict[str, Any]:
        network = {
            "hidden": [int(n) for n in self.hp.policy_hidden],
            "activation": "swish",
            "normalize_observations": bool(self.hp.normalize_observations),
        }
        # mlp_torch.HistoryMLP's state, after the filter's (lqr_torch.InLoopModule)
        state_size = (1 + (self.frames - 1) * self.frame_size if self.frames > 1 else 0) + (
            self.loop.state_size if self.loop is not None else 0
        )
        desc = self._description(self.env, network, state_size, self.step)
        if self.loop is not None:
            desc["in_loop"] = self.loop.describe()
        return desc if self.frames == 1 else {**desc, "obs_history": self.frames}

    def to_torch(self) -> nn.Module:
        # lazy: torch loads for export only, not for `twowheel eval RUN_DIR`
        from ..control.lqr_torch import InLoopModule
        from ..control.mlp_torch import BraxMLP, HistoryMLP

        mlp = BraxMLP(self.params, bool(self.hp.normalize_observations))
        policy = mlp if self.frames == 1 else HistoryMLP(mlp, self.frames, self.frame_size)
        if self.loop is None:
            return policy
        return InLoopModule(self.loop, policy)
