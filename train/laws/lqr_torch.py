"""The classical laws as torch modules for torch.export: `lqr-raw` (LQRPolicy.act), `lqr`
(FullLQR.step), `lqr-planar` (FilteredLQR.step) and a learned policy in either one's loop (InLoop).

No second writing of the math: the laws are written over an array namespace, and torch's own
functions take numpy's names and keywords (arcsin, concatenate, clip, axis=), so each module calls
its law with `torch` as the namespace, as C MuJoCo's batch calls it with numpy and the MJX step with
jax. The law's arrays become float32 tensors once (`on_torch`), the program's constants.

The filter's state goes in and out as a tensor, `(obs, state) -> (action, next_state)`:
torch.export captures a pure function of its inputs, so state passed explicitly works at any batch
size, persists wherever the caller keeps it, and resets with torch alone (`torch.zeros(B, n)` starts
every episode from its measurement). A buffer would fix the batch size at export time and need a
second entry point to reset.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

from .estimator import FilteredLQR
from .full_lqr import FullLQR
from .lqr import LQRPolicy

if TYPE_CHECKING:
    from .in_loop import InLoop


def on_torch(law: Any, seen: dict[int, torch.Tensor] | None = None) -> Any:
    """A copy of a law (a frozen dataclass, nested) with every numpy array a float32 tensor.

    Without it each call would cast float64 constants, and an array two parts of a law share (the
    leg grid) would be two constants on one storage, which torch.export's archive warns of.
    """
    seen = {} if seen is None else seen
    if isinstance(law, np.ndarray):
        if id(law) not in seen:
            seen[id(law)] = torch.as_tensor(law, dtype=torch.float32).clone()
        return seen[id(law)]
    if dataclasses.is_dataclass(law):
        fields = {f.name: on_torch(getattr(law, f.name), seen) for f in dataclasses.fields(law)}
        return dataclasses.replace(law, **fields)
    return law


class LQRModule(nn.Module):
    """`lqr-raw`: obs [B, OBS] -> action [B, 4]."""

    def __init__(self, law: LQRPolicy) -> None:
        super().__init__()
        self.law = on_torch(law)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.law.act(torch, obs)


class FilteredLQRModule(nn.Module):
    """`lqr` (FullLQR) or `lqr-planar` (FilteredLQR): (obs [B, OBS], state [B, state_size]) ->
    (action [B, 4], next state)."""

    def __init__(self, law: FullLQR | FilteredLQR) -> None:
        super().__init__()
        self.law = on_torch(law)
        self.state_size = law.state_size

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.law.step(torch, obs, state)


class InLoopModule(nn.Module):
    """A learned policy in a classical law's loop: (obs [B, OBS], state [B, filter + the policy's])
    -> (action, next state). The filter's state comes first, then the policy's own (a history's)."""

    def __init__(self, loop: InLoop, policy: nn.Module) -> None:
        super().__init__()
        self.loop, self.policy = on_torch(loop), policy
        self.stateful_policy = hasattr(policy, "state_size")
        self.filter_size = loop.state_size

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.filter_size
        lqr, filt, seen = self.loop.observe(torch, obs, state[:, :n])
        if self.stateful_policy:
            action, own = self.policy(seen, state[:, n:])
        else:
            action, own = self.policy(seen), state[:, n:]
        return self.loop.command(torch, lqr, action), torch.cat([filt, own], -1)
