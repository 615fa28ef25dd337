"""Parity with the LQR: the scenarios a trained policy meets the LQR on, and its figures there.

Balance runs meet the tilt-recovery sweep (parity: a success rate at least the LQR's); drive runs the
four tracking scenarios (parity: no more falls and a tracking error, speed RMSE [m/s] + yaw-rate
RMSE [rad/s] averaged over them, at most the LQR's). scripts/bench_parity.py times a run to parity;
scripts/sweep.py scores training variants with the same figures.
"""

from __future__ import annotations

import pickle

import numpy as np

from twowheel.train.controllers.base import Controller
from twowheel.train.evaluate import metrics
from twowheel.train.runs import Checkpoint, RunDir, checkpoint_meta
from twowheel.train.scenarios import Scenario, suite


def parity_scenarios(task_name: str, episodes: int) -> list[Scenario]:
    """Balance: the tilt-recovery sweep; drive: the four tracking scenarios."""
    scenarios = suite(task_name, episodes)
    return scenarios[:1] if task_name == "balance" else [s for s in scenarios if s.kind == "tracking"]


def checkpoint_policy(run: RunDir, ck: Checkpoint) -> Controller:
    """The deterministic policy of one checkpoint of a brax_ppo run (not only its newest)."""
    from twowheel.train.controllers.brax_policy import BraxPolicy

    cfg = run.config
    _, payload = run.load_checkpoint(ck, expected=checkpoint_meta(cfg))
    return BraxPolicy(run.path.name, pickle.loads(payload), cfg.train, cfg.env, ck.step)


def summarize(
    task_name: str, scenarios: list[Scenario], traces: dict
) -> tuple[float, float, list[tuple[float, float]]]:
    """(success rate, tracking error or nan, [(speed, yaw-rate RMSE)] per scenario) from run_suite's
    traces (which may hold more scenarios than these)."""
    rows = [metrics(sc, traces[sc.name]) for sc in scenarios]
    success = float(np.mean([r["success_rate"] for r in rows]))
    pairs = [(r.get("speed_rmse_m_s", np.nan), r.get("yaw_rate_rmse_rad_s", np.nan)) for r in rows]
    if task_name == "balance":
        return success, float("nan"), pairs
    err = [v + w if np.isfinite(v + w) else np.inf for v, w in pairs]  # a scenario lost to falls: inf
    return success, float(np.mean(err)), pairs
