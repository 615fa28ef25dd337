"""The learned policies' deterministic actions as torch modules, for export (Controller.to_torch).

Each is tested against its training library's own inference (brax's jitted policy, SB3's predict).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
from torch import nn


class BraxMLP(nn.Module):
    """brax PPO's deterministic policy: normalize, MLP with swish between layers, tanh(loc)."""

    def __init__(self, params: dict[str, Any], normalize: bool) -> None:
        super().__init__()
        layers = params["policy"]["params"]
        names = sorted(layers, key=lambda k: int(k.rsplit("_", 1)[1]))  # hidden_10 after hidden_9
        mods: list[nn.Module] = []
        for i, name in enumerate(names):
            kernel = np.asarray(layers[name]["kernel"], np.float32)
            bias = np.asarray(layers[name]["bias"], np.float32)
            if i == len(names) - 1:  # [loc, scale] of a tanh-normal: the deterministic action is tanh(loc)
                kernel, bias = kernel[:, : kernel.shape[1] // 2], bias[: bias.shape[0] // 2]
            mods.append(_linear(kernel, bias))
            if i < len(names) - 1:
                mods.append(nn.SiLU())  # brax's default activation for PPO networks
        self.body = nn.Sequential(*mods)
        norm = params["normalizer"]
        mean, std = np.asarray(norm["mean"], np.float32), np.asarray(norm["std"], np.float32)
        if not normalize:
            mean, std = np.zeros_like(mean), np.ones_like(std)
        self.register_buffer("obs_mean", torch.from_numpy(mean))
        self.register_buffer("obs_std", torch.from_numpy(std))

    def hidden(self) -> list[int]:
        """The hidden layers' widths."""
        return [m.out_features for m in self.body if isinstance(m, nn.Linear)][:-1]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body((obs - self.obs_mean) / self.obs_std))


class HistoryMLP(nn.Module):
    """A policy on its last `frames` observations, oldest first, kept as its state:
    (obs [B, OBS], state [B, 1 + (frames - 1) * OBS]) -> (action, next state).

    state[:, 0] is 1 once an episode has begun, then come the frames before this one, oldest first.
    Zeros start an episode: every earlier frame is this first observation, as envs.wrappers.ObsHistory
    fills them at reset. State in and out rather than a buffer, as the `lqr` export (lqr_torch.py).
    """

    def __init__(self, core: nn.Module, frames: int, obs_size: int) -> None:
        super().__init__()
        if frames < 2:
            raise ValueError(f"a history needs at least 2 frames, got {frames}")
        self.core, self.frames, self.obs_size = core, int(frames), int(obs_size)
        self.state_size = 1 + (self.frames - 1) * self.obs_size

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        begun = state[:, :1] > 0
        past = torch.where(begun, state[:, 1:], obs.repeat(1, self.frames - 1))
        frames = torch.cat([past, obs], -1)
        return self.core(frames), torch.cat([torch.ones_like(state[:, :1]), frames[:, self.obs_size :]], -1)


class SB3Actor(nn.Module):
    """SB3 ActorCriticPolicy's deterministic action: policy_net, action_net, clipped as predict clips."""

    def __init__(self, policy: Any) -> None:
        super().__init__()
        self.policy_net = copy.deepcopy(policy.mlp_extractor.policy_net).cpu()
        self.action_net = copy.deepcopy(policy.action_net).cpu()

    def hidden(self) -> list[int]:
        """The hidden layers' widths."""
        return [m.out_features for m in self.policy_net.modules() if isinstance(m, nn.Linear)]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.action_net(self.policy_net(obs)), -1.0, 1.0)


def _linear(kernel: np.ndarray, bias: np.ndarray) -> nn.Linear:
    """A dense layer from a (kernel [in, out], bias [out]) pair."""
    lin = nn.Linear(kernel.shape[0], kernel.shape[1])
    with torch.no_grad():
        lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(kernel.T)))
        lin.bias.copy_(torch.from_numpy(np.array(bias)))  # a copy: the params may be read-only
    return lin
