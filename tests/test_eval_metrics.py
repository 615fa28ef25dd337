"""The eval's standing metrics on made-up traces: drift, sway and pitch RMS tell a rocking robot apart."""

from __future__ import annotations

import numpy as np

from twowheel.train.eval.evaluate import metrics
from twowheel.train.eval.scenarios import Scenario


def _standing_trace(x: np.ndarray, pitch: np.ndarray) -> dict:
    """A 2-episode standing trace whose bases move along world x as `x` [T] says."""
    steps = len(x)
    xy = np.zeros((steps, 2, 2))
    xy[:, :, 0] = x[:, None]
    return {
        "xy": xy,
        "pitch": np.tile(pitch[:, None], (1, 2)),
        "torque": np.zeros((steps, 2, 2)),
        "torque_limit": 5.0,
        "fallen": np.zeros(2, bool),
        "labels": np.zeros(2),
        "dt": 0.02,
    }


def test_a_rocking_robot_shows_sway_and_pitch_where_drift_misses_it():
    t = np.arange(1500) * 0.02
    swing = 0.2 * np.sin(2 * np.pi * 0.3 * t)  # 9 whole periods in 30 s: it ends where it began
    standing = Scenario("standing_30s", "standing", [])
    rocking = metrics(standing, _standing_trace(swing, np.deg2rad(5) * swing / 0.2))
    assert rocking["drift_m"] < 0.01
    assert abs(rocking["sway_m"] - 0.2 / np.sqrt(2)) < 0.005  # the rms of a sine of amplitude 0.2 m
    assert abs(rocking["pitch_rms_deg"] - 5 / np.sqrt(2)) < 0.05
    creep = metrics(standing, _standing_trace(0.02 * t, 0.0 * t))
    assert abs(creep["drift_m"] - 0.6) < 0.001 and creep["pitch_rms_deg"] == 0.0
    assert abs(creep["sway_m"] - 0.6 / np.sqrt(12)) < 0.005  # a uniform ramp about its mean
