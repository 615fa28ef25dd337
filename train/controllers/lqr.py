"""The classical controllers: `lqr` (estimator + gain-scheduled LQR + held legs) and `lqr-raw`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from twowheel import envs
from twowheel.envs import robot
from twowheel.train.control.estimator import STATE_SIZE, FilteredLQR, StatefulController
from twowheel.train.control.lqr import LQRPolicy
from twowheel.train.controllers.base import Controller

if TYPE_CHECKING:
    from torch import nn


class LQR(Controller):
    """FilteredLQR (`lqr`: its filter state kept between steps) or LQRPolicy (`lqr-raw`: stateless)."""

    def __init__(self, law: FilteredLQR | LQRPolicy) -> None:
        self.law = law
        self.filtered = isinstance(law, FilteredLQR)
        self._stateful = StatefulController(law) if self.filtered else None
        super().__init__("lqr" if self.filtered else "lqr-raw", "lqr")

    @classmethod
    def build(cls, filtered: bool) -> LQR:
        """The controller designed on the robot's MJCF at its control rate."""
        law = FilteredLQR if filtered else LQRPolicy
        return cls(law.build(robot.load_model(), robot.CONTROL_DT))

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._stateful is not None:
            return self._stateful.act(obs)
        return self.law.act(np, np.asarray(obs, np.float64))

    def reset(self, batch_size: int) -> None:
        if self._stateful is not None:
            self._stateful.reset(batch_size)

    def describe(self) -> dict[str, Any]:
        lqr = self.law.lqr if self.filtered else self.law
        network = {
            "legs": [float(v) for v in lqr.schedule.legs],
            "gains": np.asarray(lqr.schedule.gains).tolist(),
            "max_action": float(lqr.max_action),
            "design_dt": float(lqr.schedule.dt),
            "estimator": self.filtered,
        }
        if self.filtered:
            network["leg_offset"] = float(self.law.leg_offset)
        return self._description(envs.default_config("balance"), network, STATE_SIZE if self.filtered else 0)

    def to_torch(self) -> nn.Module:
        # lazy: torch loads for export only, not for `twowheel eval lqr`
        from twowheel.train.control import lqr_torch

        if self.filtered:
            return lqr_torch.FilteredLQRModule(self.law)
        return lqr_torch.LQRModule(self.law)
