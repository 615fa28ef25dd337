"""The Controller interface: all that eval, export and the launcher see of a controller.

An LQR, a Brax policy, an SB3 policy and an exported file all act on the observation batch the
envs give, `act(obs [B, OBS_SIZE]) -> actions [B, 4]` in [-1, 1], start episodes with `reset(B)`,
say what they are with `describe()`, and carry their own torch form, `to_torch()`.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, Any

import numpy as np

from ...envs.config import EnvConfig

if TYPE_CHECKING:
    from torch import nn


class ControllerError(Exception):
    """A controller argument that names nothing loadable, or a controller that cannot do this (one line)."""


class Controller(abc.ABC):
    """One controller, whatever made it; `name` labels it in reports, `kind` says what made it: an
    algorithm's name, registry.LAW_KIND (a classical law) or registry.FILE_KIND (an exported file)."""

    def __init__(self, name: str, kind: str) -> None:
        self.name, self.kind = name, kind

    @abc.abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions [B, 4] in [-1, 1] (order envs.task.ACTIONS) for a float observation batch [B, OBS_SIZE]."""

    def reset(self, batch_size: int) -> None:  # noqa: B027 (the stateless controllers' reset)
        """Start `batch_size` new episodes; a controller without memory between steps has nothing to do."""

    def torque_cap(self) -> float | None:
        """The largest wheel torque [N m] the controller commands by its own design, below the
        motors' limit (the LQRs' traction cap); None: the motors' limit is its only cap."""
        return None

    @abc.abstractmethod
    def describe(self) -> dict[str, Any]:
        """Metadata for reports, checkpoints and export: kind, ctrl_dt, env (config), network, state_size."""

    @abc.abstractmethod
    def to_torch(self) -> nn.Module:
        """`act` as a torch module: obs [B, OBS] float32 -> actions [B, 4]; with state (describe()'s
        state_size > 0), (obs, state [B, state_size]) -> (actions, next state), zeros starting afresh."""

    def _description(
        self, env: EnvConfig, network: dict[str, Any], state_size: int = 0, step: int | None = None
    ) -> dict[str, Any]:
        """describe()'s dict for a controller made for env config `env` (from a checkpoint at `step`)."""
        out = {
            "name": self.name,
            "kind": self.kind,
            "ctrl_dt": float(env.ctrl_dt),
            "env": env,
            "network": network,
            "state_size": state_size,
        }
        return out if step is None else {**out, "checkpoint_step": int(step)}
