"""Parity with the LQR: the scenarios a trained policy meets the LQR on, and its figures there.

A task names the kinds of its own suite's scenarios that count (Task.parity): balance the
tilt-recovery sweep and the two push sweeps, drive the tracking scenarios. Parity is a success rate
on each at least the LQR's and, where they track commands, a tracking error (speed RMSE [m/s] +
yaw-rate RMSE [rad/s], averaged over them) at most the LQR's.
scripts/bench_parity.py times a run to parity; scripts/sweep.py scores training variants with the
same figures.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...envs import tasks
from ...envs.scenario import Scenario
from .evaluate import metrics
from .scenarios import suite


class Figures(NamedTuple):
    """One controller's parity figures over the parity scenarios (in their order)."""

    success: list[float]  # success rate per scenario
    error: float  # mean speed + yaw-rate RMSE over the tracking scenarios (inf where all fell); nan: none
    rmse: list[tuple[float, float]]  # (speed, yaw-rate RMSE) per scenario (nan: none measured)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success))

    def at_parity_with(self, lqr: Figures) -> bool:
        """Every scenario's success rate at least the LQR's, and (drive) a tracking error at most its."""
        ok = all(mine >= theirs for mine, theirs in zip(self.success, lqr.success))
        return ok and not self.error > lqr.error  # nan (no tracking) compares false: no error figure


def parity_scenarios(task_name: str, episodes: int) -> list[Scenario]:
    """The scenarios of the task's own suite (its first) of the kinds its parity counts."""
    task = tasks.get(task_name)
    return [s for s in suite(task.own_suite, episodes) if s.kind in task.parity]


def summarize(scenarios: list[Scenario], traces: dict) -> Figures:
    """The parity figures from run_suite's traces (which may hold more scenarios than these)."""
    rows = [metrics(sc, traces[sc.name]) for sc in scenarios]
    success = [float(r["success_rate"]) for r in rows]
    pairs = [(r.get("speed_rmse_m_s", np.nan), r.get("yaw_rate_rmse_rad_s", np.nan)) for r in rows]
    tracked = [pair for sc, pair in zip(scenarios, pairs) if sc.kind == "tracking"]
    if not tracked:
        return Figures(success, float("nan"), pairs)
    err = [v + w if np.isfinite(v + w) else np.inf for v, w in tracked]  # a scenario lost to falls: inf
    return Figures(success, float(np.mean(err)), pairs)
