"""The LQR baseline: discrete LQR on the analytic model, gain-scheduled over leg extension.

u = -K(leg) (x - x_ref), x = (x, pitch, yaw, v, pitch_rate, yaw_rate), u = wheel torques (L, R),
clipped to the motors' limits. Tracking: x_ref = (x_ref, 0, yaw_ref, v_cmd, 0, yaw_rate_cmd), where
the task integrates x_ref and yaw_ref from the commands, so a velocity command is held without
steady-state error and "stand still" is the special case v_cmd = yaw_rate_cmd = 0.

Weights, by Bryson's rule (Q_ii = 1 / max_i^2, R_jj = 1 / max_j^2) from what a good balancer does:
- pitch 0.05 rad (3 deg) and pitch rate 0.5 rad/s: the body is what must stay up; tight.
- position 0.10 m, velocity 0.5 m/s: returns within a few cm without lunging on a push.
- yaw 0.10 rad, yaw rate 0.5 rad/s: heading is decoupled and cheap to hold.
- torque 1.5 N m per wheel (limit 5): a 10-15 deg tilt is caught without saturating for long,
  while larger ones use the full range (the controller is clipped, not redesigned).
The discrete design at the control period (zero-order hold) accounts for the sampling the
controller really has; a continuous design at 50 Hz loses margin. `tests/test_lqr.py` shows the
result recovering from tilt and tracking speed in C MuJoCo with saturation.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import scipy.linalg

from envs import dynamics
from envs.robot import leg_range, params_at

MAX_DEVIATION = {"x": 0.10, "pitch": 0.05, "yaw": 0.10, "v": 0.5, "pitch_rate": 0.5, "yaw_rate": 0.5}
MAX_TORQUE = 1.5  # N m, Bryson scale of each wheel torque


def weights() -> tuple[np.ndarray, np.ndarray]:
    """(Q [6, 6], R [2, 2]) from MAX_DEVIATION and MAX_TORQUE."""
    q = np.diag([1 / MAX_DEVIATION[s] ** 2 for s in dynamics.STATE])
    return q, np.eye(2) / MAX_TORQUE**2


def discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization of x' = A x + B u at period dt."""
    n, m = b.shape
    big = scipy.linalg.expm(np.block([[a, b], [np.zeros((m, n + m))]]) * dt)
    return big[:n, :n], big[:n, n:]


def lqr_gain(a: np.ndarray, b: np.ndarray, dt: float | None) -> np.ndarray:
    """K [2, 6] for u = -K x: discrete at period dt (ZOH) or continuous when dt is None."""
    q, r = weights()
    if dt is None:
        p = scipy.linalg.solve_continuous_are(a, b, q, r)
        return np.linalg.solve(r, b.T @ p)
    ad, bd = discretize(a, b, dt)
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    return np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)


def closed_loop_poles(a: np.ndarray, b: np.ndarray, k: np.ndarray, dt: float | None) -> np.ndarray:
    """Eigenvalues of A - B K (continuous) or of Ad - Bd K (discrete, z-plane)."""
    if dt is None:
        return np.linalg.eigvals(a - b @ k)
    ad, bd = discretize(a, b, dt)
    return np.linalg.eigvals(ad - bd @ k)


@dataclasses.dataclass(frozen=True)
class GainSchedule:
    """LQR gains at a grid of leg extensions, interpolated linearly in between."""

    legs: np.ndarray  # [n] slide positions, increasing
    gains: np.ndarray  # [n, 2, 6]
    torque_limit: float
    wheel_radius: float
    dt: float

    @classmethod
    def design(cls, model: mujoco.MjModel, dt: float, points: int = 7) -> GainSchedule:
        lo, hi = leg_range(model)
        legs = np.linspace(lo, hi, points)
        gains = []
        for leg in legs:
            a, b = dynamics.linearize(params_at(model, leg))
            gains.append(lqr_gain(a, b, dt))
        p = params_at(model, lo)
        return cls(legs, np.stack(gains), p.torque_limit, p.wheel_radius, dt)

    def gain(self, leg: float) -> np.ndarray:
        """K [2, 6] at leg extension `leg` (clamped to the grid)."""
        flat = self.gains.reshape(len(self.legs), -1)
        k = [np.interp(leg, self.legs, flat[:, i]) for i in range(flat.shape[1])]
        return np.asarray(k).reshape(2, 6)

    def torques(self, state: np.ndarray, ref: np.ndarray, leg: float) -> np.ndarray:
        """Saturated wheel torques (L, R) [N m] for reduced state and reference (order STATE)."""
        u = -self.gain(leg) @ (np.asarray(state) - np.asarray(ref))
        return np.clip(u, -self.torque_limit, self.torque_limit)
