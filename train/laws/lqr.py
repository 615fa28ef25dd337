"""The LQR baseline: discrete LQR on the analytic model, gain-scheduled over leg extension.

u = -K(leg) (x - x_ref), x = (x, pitch, yaw, v, pitch_rate, yaw_rate), u = wheel torques (L, R),
clipped to the motors' limits. Tracking: x_ref = (x_ref, 0, yaw_ref, v_cmd, 0, yaw_rate_cmd), where
the task integrates x_ref and yaw_ref from the commands (kept on the env's `reference_leash` of the
robot), so a velocity command is held without steady-state error and "stand still" is the special
case v_cmd = yaw_rate_cmd = 0.

Weights, by Bryson's rule (Q_ii = 1 / max_i^2, R_jj = 1 / max_j^2) from what a good balancer on the
raw measurements (`lqr-raw`) does; the full controller `lqr`, on its filtered state, has its own
(train/laws/estimator.py, FILTERED_DEVIATION):
- pitch 0.05 rad (3 deg) and pitch rate 0.5 rad/s: the body is what must stay up; tight.
- position 0.30 m, velocity 1.0 m/s: on a push it rolls with the push and comes back (at most the
  leash, 0.25 m), instead of fighting it. Measured on the eval suite (MJX, 2 episodes per value):
  with 0.10 m / 0.5 m/s it recovered 30 deg tilts and 0.25 m/s kicks; with 0.30 m / 1.0 m/s,
  40 deg and 0.5-0.75 m/s, and it still returns within 5 cm in 5 s (tests/test_lqr.py).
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

from ...envs import default_config, dynamics
from ...envs.robot import leg_range, params_at
from ...envs.task import TaskSpec, obs_slices

MAX_DEVIATION = {"x": 0.30, "pitch": 0.05, "yaw": 0.10, "v": 1.0, "pitch_rate": 0.5, "yaw_rate": 0.5}
MAX_TORQUE = 1.5  # N m, Bryson scale of each wheel torque
LEG_SPEED = 0.25  # m/s, how fast the LQR's leg controller moves the legs to a new height
TRACTION_MU = 0.7  # friction the LQR's torque cap assumes (the envs randomize 0.7..1.2)
LEVEL_RATE = 0.05  # share of the roll error the leg levelling removes per step (~0.4 s; 0.1 tipped it)
LEVEL_DEADBAND_DEG = 3.0  # roll the levelling leaves alone: flat-ground noise (~1 deg) and push transients


def weights(
    deviation: dict[str, float] = MAX_DEVIATION, max_torque: float = MAX_TORQUE
) -> tuple[np.ndarray, np.ndarray]:
    """(Q [6, 6], R [2, 2]) by Bryson's rule from the largest deviations and torque."""
    q = np.diag([1 / deviation[s] ** 2 for s in dynamics.STATE])
    return q, np.eye(2) / max_torque**2


def discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization of x' = A x + B u at period dt."""
    n, m = b.shape
    big = scipy.linalg.expm(np.block([[a, b], [np.zeros((m, n + m))]]) * dt)
    return big[:n, :n], big[:n, n:]


def lqr_gain(
    a: np.ndarray, b: np.ndarray, dt: float | None, q_r: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """K [2, 6] for u = -K x: discrete at period dt (ZOH) or continuous when dt is None; weights
    `q_r` (default: weights())."""
    q, r = q_r if q_r is not None else weights()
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
    def design(
        cls,
        model: mujoco.MjModel,
        dt: float,
        points: int = 7,
        q_r: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> GainSchedule:
        lo, hi = leg_range(model)
        legs = np.linspace(lo, hi, points)
        gains = []
        for leg in legs:
            a, b = dynamics.linearize(params_at(model, leg))
            gains.append(lqr_gain(a, b, dt, q_r))
        p = params_at(model, lo)
        return cls(legs, np.stack(gains), p.torque_limit, p.wheel_radius, dt)

    def gain(self, leg: float) -> np.ndarray:
        """K [2, 6] at leg extension `leg` (clamped to the grid)."""
        flat = self.gains.reshape(len(self.legs), 12)
        return (grid_weights(np, self.legs, np.asarray(leg, float)) @ flat).reshape(2, 6)

    def torques(self, state: np.ndarray, ref: np.ndarray, leg: float) -> np.ndarray:
        """Saturated wheel torques (L, R) [N m] for reduced state and reference (order STATE)."""
        u = -self.gain(leg) @ (np.asarray(state) - np.asarray(ref))
        return np.clip(u, -self.torque_limit, self.torque_limit)


@dataclasses.dataclass(frozen=True)
class LQRPolicy:
    """The LQR as a policy: scaled observation [..., OBS_SIZE] -> action [..., 4] in [-1, 1].

    It sees exactly what a learned policy sees (noise and latency included) and estimates the
    reduced state from it: pitch from the gravity direction, forward speed from wheel speeds plus
    pitch rate, position and heading errors from the task's references. Legs: their mean follows
    the height command, their difference levels the body (the notes' kinematics: a leg difference
    d_R - d_L rolls the body by atan((d_R - d_L) / track), so on a side slope of roll error phi the
    legs need track * tan(phi) more difference; an integrator removes LEVEL_RATE of it per step
    outside a LEVEL_DEADBAND_DEG band, so on flat ground sensor noise and push transients leave
    the legs alone: measured, levelling without the band lost pushes the fixed-leg LQR survived).
    Written against an array namespace: numpy (C MuJoCo), jax (MJX) and torch (the export).
    """

    schedule: GainSchedule
    obs_scale: np.ndarray  # [OBS_SIZE]
    leg_mid: float
    leg_half: float
    max_action: float  # wheel torque cap / motor limit: the traction limit (see build)
    leg_rate: float  # largest leg action change per control step (LEG_SPEED)
    level_gain: float  # leg-difference action per unit tan(roll) per step: LEVEL_RATE * track / leg_half
    level_deadband: float  # |tan(roll)| the levelling ignores (LEVEL_DEADBAND_DEG)

    @classmethod
    def build(
        cls,
        model: mujoco.MjModel,
        ctrl_dt: float,
        traction_mu: float = TRACTION_MU,
        q_r: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> LQRPolicy:
        """The scheduled LQR (weights `q_r`, default: weights()), its wheel torques capped at what
        `traction_mu` can put on the floor.

        More torque than mu * (weight / 2) * r per wheel only spins the wheel: the LQR, which
        assumes rolling, then loses the robot. Capping at the traction of a cautious mu keeps it
        rolling on the floors the envs randomize over (tests/test_mjx_env.py).
        """
        spec = TaskSpec.build(default_config("balance"), model)
        sched = GainSchedule.design(model, ctrl_dt, q_r=q_r)
        p = params_at(model, spec.leg_lo)
        traction = traction_mu * (p.body_mass + 2 * p.wheel_mass) * p.g / 2 * p.wheel_radius
        leg_rate = LEG_SPEED * ctrl_dt / spec.leg_half
        return cls(
            sched,
            spec.obs_scale,
            spec.leg_mid,
            spec.leg_half,
            min(1.0, traction / sched.torque_limit),
            leg_rate,
            LEVEL_RATE * spec.track_width / spec.leg_half,
            float(np.tan(np.deg2rad(LEVEL_DEADBAND_DEG))),
        )

    def act(self, xp, obs):
        """Actions [..., 4] from the raw measurements of one observation."""
        raw = self.raw(xp, obs)
        return self.actions(xp, obs, raw, measured_state(xp, raw, self.schedule.wheel_radius), 0.0)

    def raw(self, xp, obs):
        """The observation in physical units (obs / obs_scale)."""
        return obs / xp.asarray(self.obs_scale, dtype=obs.dtype)

    def leg(self, xp, raw):
        """Mean leg extension [m] from the leg drives."""
        return self.leg_mid + self.leg_half * raw[..., obs_slices()["leg_pos"]].mean(axis=-1)

    def actions(self, xp, obs, raw, state, leg_offset, feedforward=None, torque=None):
        """Actions [..., 4]: the LQR on `state` (order STATE, position and heading as errors from the
        references) plus `feedforward` [2, 2] N m per (speed, yaw rate) command (None: none) and
        `torque` [..., 2] N m (None: none), legs at the height command plus `leg_offset` (action
        units)."""
        s = obs_slices()
        cmd = raw[..., s["command"]]
        zero = xp.zeros_like(cmd[..., 0])
        error = state - xp.stack([zero, zero, zero, cmd[..., 0], zero, cmd[..., 1]], axis=-1)
        leg = self.leg(xp, raw)
        legs = self.schedule.legs
        flat = xp.asarray(self.schedule.gains.reshape(len(legs), 12), dtype=raw.dtype)
        gain = (grid_weights(xp, legs, leg) @ flat).reshape(leg.shape + (2, 6))
        wheel = -(gain @ error[..., None])[..., 0]
        if feedforward is not None:
            wheel = wheel + cmd[..., :2] @ xp.asarray(feedforward, dtype=cmd.dtype).T
        if torque is not None:
            wheel = wheel + torque
        wheels = xp.clip(wheel / self.schedule.torque_limit, -self.max_action, self.max_action)
        # Legs: mean at the height command, difference levelling the roll against gravity, both at
        # a bounded rate (a step would jolt the body off the floor). tan(roll) = g_y / g_z.
        last_legs = obs[..., s["last_action"]][..., 2:]
        grav = raw[..., s["gravity"]]
        tan_roll = xp.clip(grav[..., 1] / xp.clip(grav[..., 2], None, -0.1), -1.0, 1.0)
        tan_roll = tan_roll - xp.clip(tan_roll, -self.level_deadband, self.level_deadband)
        delta = last_legs[..., 1] - last_legs[..., 0] + self.level_gain * tan_roll
        height = cmd[..., 2] + leg_offset
        target = xp.clip(xp.stack([height - 0.5 * delta, height + 0.5 * delta], axis=-1), -1.0, 1.0)
        legs = last_legs + xp.clip(target - last_legs, -self.leg_rate, self.leg_rate)
        return xp.concatenate([wheels, legs], axis=-1)


def grid_weights(xp, grid: np.ndarray, x):
    """Interpolation weights [..., n] of `x` [...] on the uniform `grid` [n], `x` clamped to it.

    np.interp as hat functions: a table of values at the grid points ([n, k]) interpolates with one
    matmul, for every entry at once, in any array namespace (the gains here, the filter's matrices
    in train/laws/estimator.py).
    """
    step = (grid[-1] - grid[0]) / (len(grid) - 1)
    x = xp.clip(x, grid[0], grid[-1])
    return xp.clip(1.0 - xp.abs(x[..., None] - xp.asarray(grid, dtype=x.dtype)) / step, 0.0, 1.0)


def measured_state(xp, raw, wheel_radius: float):
    """The reduced state (order STATE) read straight off one raw observation.

    Position and heading are the task's errors from the references; pitch from the gravity
    direction, forward speed from the wheel speeds plus pitch rate, yaw rate from the gyro.
    """

    s = obs_slices()
    gyro = raw[..., s["gyro"]]
    pitch = xp.arcsin(xp.clip(raw[..., s["gravity"]][..., 0], -1.0, 1.0))
    speed = wheel_radius * (raw[..., s["wheel_speed"]].mean(axis=-1) + gyro[..., 1])
    return xp.stack(
        [
            raw[..., s["pos_error"]][..., 0],
            pitch,
            raw[..., s["heading_error"]][..., 0],
            speed,
            gyro[..., 1],
            gyro[..., 2],
        ],
        axis=-1,
    )
