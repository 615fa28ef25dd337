"""The classical controllers: `lqr` (the planar one's wheels + the full model's LQR on the legs),
`lqr-planar` (estimator + gain-scheduled LQR + held legs) and `lqr-raw` (that LQR on raw readings)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ... import envs
from ...envs import robot
from ..config import registry
from ..laws.by_name import LAWS, Law, law_name
from ..laws.estimator import StatefulController
from ..laws.full_lqr import FullLQR
from ..laws.lqr import LQRPolicy
from .base import Controller

if TYPE_CHECKING:
    from torch import nn


class LQR(Controller):
    """FullLQR (`lqr`), FilteredLQR (`lqr-planar`), their filter state kept between steps, or
    LQRPolicy (`lqr-raw`: stateless)."""

    def __init__(self, law: Law) -> None:
        self.law = law
        self.filtered = not isinstance(law, LQRPolicy)
        self._stateful = StatefulController(law) if self.filtered else None
        super().__init__(law_name(law), registry.LAW_KIND)

    @classmethod
    def build(cls, name: str) -> LQR:
        """The controller `name` (a key of LAWS) designed on the robot's MJCF at its control rate."""
        return cls(LAWS[name].build(robot.load_model(), robot.CONTROL_DT))

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._stateful is not None:
            return self._stateful.act(obs)
        return self.law.act(np, np.asarray(obs, np.float64))

    def reset(self, batch_size: int) -> None:
        if self._stateful is not None:
            self._stateful.reset(batch_size)

    def _policy(self) -> LQRPolicy:
        """The LQRPolicy inside the law: its gains and its wheel torque cap."""
        planar = self.law.planar if isinstance(self.law, FullLQR) else self.law
        return planar.lqr if self.filtered else self.law

    def torque_cap(self) -> float:
        lqr = self._policy()
        return float(lqr.max_action * lqr.schedule.torque_limit)

    def describe(self) -> dict[str, Any]:
        planar = self.law.planar if isinstance(self.law, FullLQR) else self.law
        lqr = self._policy()
        network = {
            "legs": [float(v) for v in lqr.schedule.legs],
            "gains": np.asarray(lqr.schedule.gains).tolist(),
            "max_action": float(lqr.max_action),
            "design_dt": float(lqr.schedule.dt),
            "estimator": self.filtered,
        }
        if self.filtered:
            network["leg_offset"] = float(planar.leg_offset)
        if isinstance(self.law, FullLQR):
            network["leg_lqr"] = np.asarray(self.law.table).tolist()  # per height: K [2, 5], feedforward (4)
        state = self.law.state_size if self.filtered else 0
        return self._description(envs.default_config(envs.tasks.DEFAULT), network, state)

    def to_torch(self) -> nn.Module:
        # lazy: torch loads for export only, not for `twowheel eval lqr`
        from ..laws import lqr_torch

        if self.filtered:
            return lqr_torch.FilteredLQRModule(self.law)
        return lqr_torch.LQRModule(self.law)
