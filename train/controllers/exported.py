"""An exported policy file as a controller: the torch.export program, its commands scaled back to actions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..config import registry
from ..runs import policy_file
from .base import Controller, ControllerError


class ExportedPolicy(Controller):
    """policy_file.load's program; a policy with state keeps it here between steps."""

    def __init__(self, path: Path) -> None:
        try:
            self.module, self.meta = policy_file.load(path)
        except policy_file.ExportError as e:  # its message names the file already
            raise ControllerError(str(e)) from None
        name = path.stem if path.stem != "policy" else path.parent.name + "/policy.pt2"
        super().__init__(name, registry.FILE_KIND)
        self.path = path
        self._state = torch.zeros(0, self.meta["state_size"])

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(np.asarray(obs, np.float32))
        with torch.no_grad():
            if not self.meta["state_size"]:
                return policy_file.commands_to_actions(self.meta, self.module(x).numpy())
            if self._state.shape[0] != x.shape[0]:  # a caller that never resets starts afresh too
                self.reset(x.shape[0])
            commands, self._state = self.module(x, self._state)
        return policy_file.commands_to_actions(self.meta, commands.numpy())

    def reset(self, batch_size: int) -> None:
        self._state = torch.zeros(batch_size, self.meta["state_size"])

    def torque_cap(self) -> float | None:
        """An exported LQR's cap, from the max_action its file records (a policy's: None)."""
        law = self.meta["kind"] == registry.LAW_KIND
        max_action = self.meta.get("network", {}).get("max_action") if law else None
        return None if max_action is None else float(max_action * self.meta["torque_limit"])

    def describe(self) -> dict[str, Any]:
        keys = ("ctrl_dt", "network", "state_size", "checkpoint_step")
        return {
            "name": self.name,
            "kind": self.kind,
            "file_kind": self.meta["kind"],
            "path": str(self.path),
        } | {k: self.meta[k] for k in keys if k in self.meta}

    def to_torch(self) -> nn.Module:
        raise ControllerError(f"{self.path}: already an exported policy")
