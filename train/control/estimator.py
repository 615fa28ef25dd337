"""The full classical baseline `lqr`: a Kalman filter, the gain-scheduled LQR with its own weights, legs held.

- Estimator: discrete, at the control period, on the analytic model (envs/dynamics.py). State
  z = (pos_error, pitch, heading_error, v, pitch_rate, yaw_rate); measurements MEASUREMENTS, the
  ones a policy gets; R from the env config's obs_noise, Q from the model's error and the
  config's randomization; the commanded torques enter `latency` late (delayed_input); gains
  scheduled over leg extension; restarts from the measurement on the first step and on a gated
  innovation (GATE, RESTART_STEPS).
- Regulator: train/control/lqr.py's LQR with FILTERED_DEVIATION / FILTERED_MAX_TORQUE, a torque cap at
  FILTERED_TRACTION_MU, and the wheels' damping torque at the commanded speed and yaw rate
  (damping_feedforward).
- Legs: the command plus the servos' sag under load (envs.robot.leg_sag).

The law is written once over an array namespace: numpy for C MuJoCo, jax for MJX, torch for the
export (train/control/lqr_torch.py). Design, tuning and the ablation: docs/lqr.md.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import scipy.linalg

from twowheel.envs import default_config, dynamics, sensors
from twowheel.envs.config import EnvConfig
from twowheel.envs.robot import Params, leg_sag, params_at
from twowheel.envs.task import obs_slices
from twowheel.train.control.lqr import (
    MAX_TORQUE,
    LQRPolicy,
    discretize,
    grid_weights,
    measured_state,
    weights,
)

MEASUREMENTS = ("pitch", "gyro_pitch", "gyro_yaw", "wheel_L", "wheel_R", "pos_error", "heading_error")
# Innovation gate: the 99.9% point of chi-square with 7 degrees of freedom. A normalized innovation
# beyond it is what the Gaussian model cannot explain (a push, a bump, a slope, a large tilt far
# from the linearization): the estimate restarts from that measurement, as at an episode start.
GATE = 24.3
STATE_SIZE = 9  # estimate [6], the previous wheel actions [2], updates since the (re)start (0: none) [1]
# Steps after a (re)start that use the time-varying Kalman gains (design_at) before the steady one.
RESTART_STEPS = 25

# The LQR of the full controller, Bryson maxima as train/control/lqr.py's. The raw LQR's weights are set by
# the measurement noise: high gains on speed and pitch pass the 0.2 rad/s wheel-speed noise straight
# to the motors. On the estimate (on a driving episode pitch ~6x, speed ~2.3x less noisy than the
# raw reading) the regulator can afford more bandwidth: speed held to 0.1 m/s and pitch to 0.1 rad
# (the lean an acceleration needs), torque up to the motors' 5 N m, and position loose (3 m), so a
# speed step is followed on speed and the distance lost while leaning is made up slowly instead of
# by an overshoot. Measured on the C MuJoCo eval suite (16 episodes per value; docs/experiments.md):
# speed-step RMSE 0.120 -> 0.107 m/s (the linear model's own floor for that step, which must first
# lean, is 0.104); a tighter position (1 m) or looser speed (0.2 m/s) cost 0.005-0.02 m/s.
FILTERED_DEVIATION = {"x": 3.0, "pitch": 0.10, "yaw": 0.10, "v": 0.10, "pitch_rate": 0.5, "yaw_rate": 0.5}
FILTERED_MAX_TORQUE = 5.0  # N m, Bryson scale of each wheel torque: the motor limit
# Torque cap at the traction of mu 0.8 (raw LQR: 0.7). A 40 deg tilt is braked at the cap; at 0.7
# this controller lost 3 (raw LQR weights) to 6 (the weights above) of the 16 such episodes, at 0.8
# none, and the friction 0.3 floor (where both caps exceed the traction) lost no more episodes.
FILTERED_TRACTION_MU = 0.8


def measurement_matrix(p: Params) -> np.ndarray:
    """C [7, 6]: y = C z, order MEASUREMENTS and dynamics.STATE."""
    r, half = p.wheel_radius, p.track_width / 2
    c = np.zeros((len(MEASUREMENTS), len(dynamics.STATE)))
    c[0, 1] = c[1, 4] = c[2, 5] = c[5, 0] = c[6, 2] = 1.0
    c[3:5, 3], c[3:5, 4], c[3:5, 5] = 1 / r, -1.0, [-half / r, half / r]
    return c


def measurement_noise(cfg: EnvConfig) -> np.ndarray:
    """R [7, 7]: the env's obs_noise, per measurement, in physical units (pitch: asin at 0 of gravity_x)."""
    n = cfg.obs_noise
    std = [n["gravity"], n["gyro"], n["gyro"], n["wheel_speed"], n["wheel_speed"], n["pos_error"]]
    return np.diag(np.square([*std, n["heading_error"]]))


# One-step prediction error of the model against C MuJoCo [per control period] (x, pitch, yaw, v,
# pitch rate, yaw rate), measured standing with the default noise on the nominal robot. In speed it
# is mostly the latency spread: the action's step-to-step change acting 0 or 1 substep late where
# the model assumes the mean (at the true latency 3.5x less over 10 steps); leg motion adds little
# (docs/lqr.md).
MODEL_ERROR = (1e-4, 2e-4, 1e-4, 7e-4, 6e-4, 2e-4)


def process_noise(cfg: EnvConfig, p: Params, b_d: np.ndarray, dt: float) -> np.ndarray:
    """Q [6, 6] per control period: what moves the robot that the model does not know.

    - MODEL_ERROR, the model's own one-step error, white.
    - COM shift U(-com_shift, com_shift): a gravity torque m_B g dx (std m_B g com_shift / sqrt(3))
      over the inertia about the axle, a pitch acceleration; motor strength U(lo, hi): a torque
      error of its spread around 1 at the LQR's typical torque (MAX_TORQUE) through B_d. Both are
      constant in an episode, so they enter as a random walk that reaches its std over one episode
      (variance x dt / episode_s per period), not as white noise of that std every period.
    - Pushes are left out: rare impulses (U(0, push_speed) every push_interval_s) that, spread as
      white noise, give 0.013 m/s per period, the wheel-speed noise itself, and the filter would
      not filter speed at all. The filter recovers from a kick at its own bandwidth (the push
      scenarios of the eval suite measure it).
    Accelerations change velocities and, over half a period, positions (G = [dt/2; 1]).
    """
    mass, share = p.body_mass, dt / cfg.episode_s
    inertia = p.body_inertia[1] + mass * p.com_height**2
    com = (mass * p.g * cfg.com_shift / np.sqrt(3) / inertia * dt) ** 2 * share
    g = np.vstack([dt / 2 * np.eye(3), np.eye(3)])
    lo, hi = cfg.motor_strength
    strength = ((hi - lo) ** 2 / 12 + ((lo + hi) / 2 - 1) ** 2) * MAX_TORQUE**2 * share
    return np.diag(np.square(MODEL_ERROR)) + com * np.outer(g[:, 1], g[:, 1]) + strength * b_d @ b_d.T


def damping_feedforward(p: Params) -> np.ndarray:
    """[2, 2]: the wheel torques (L, R) per unit (speed, yaw rate) command that the wheels' viscous
    damping takes at that steady motion, wheel rates (v -+ yaw_rate d / 2) / r."""
    k, half = p.wheel_damping / p.wheel_radius, p.track_width / 2
    return np.array([[k, -k * half], [k, k * half]])


def delayed_input(a: np.ndarray, b: np.ndarray, dt: float, delay: float) -> tuple[np.ndarray, ...]:
    """(Ad, B_now, B_held): z+ = Ad z + B_now u_k + B_held u_(k-1), u_(k-1) held for `delay` first."""
    ad_delay, bd_delay = discretize(a, b, delay)
    ad_rest, bd_rest = discretize(a, b, dt - delay)
    return ad_rest @ ad_delay, bd_rest, ad_rest @ bd_delay


def estimator_poles(ad: np.ndarray, c: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Eigenvalues of the estimate's error dynamics, (I - L C) Ad (z-plane)."""
    return np.linalg.eigvals((np.eye(len(ad)) - gain @ c) @ ad)


def design_at(model: mujoco.MjModel, leg: float, dt: float, cfg: EnvConfig) -> dict[str, np.ndarray]:
    """The estimator at one leg extension: Ad, B_now, B_held, C, L."""
    p = params_at(model, leg)
    a, b = dynamics.linearize(p)
    delay = cfg.latency_substeps_max / 2 * model.opt.timestep  # the mean of the env's latency
    ad, b_now, b_held = delayed_input(a, b, dt, delay)
    c = measurement_matrix(p)
    q, r = process_noise(cfg, p, b_now + b_held, dt), measurement_noise(cfg)
    cov = scipy.linalg.solve_discrete_are(ad.T, c.T, q, r)
    s = c @ cov @ c.T + r
    gain = cov @ c.T @ np.linalg.inv(s)
    # After a (re)start from one measurement the estimate's covariance is the least-squares one,
    # (C^T R^-1 C)^-1, far above the steady state: the Kalman gains from there, step by step.
    # The gate judges each innovation by its covariance at that step too.
    post, after, covs = np.linalg.inv(c.T @ np.linalg.inv(r) @ c), [], []
    for _ in range(RESTART_STEPS):
        prior = ad @ post @ ad.T + q
        covs.append(c @ prior @ c.T + r)
        k = prior @ c.T @ np.linalg.inv(covs[-1])
        post = (np.eye(len(ad)) - k @ c) @ prior
        after.append(k)
    gains, covs = np.stack([*after, gain]), np.stack([*covs, s])
    return {
        "ad": ad,
        "b_now": b_now,
        "b_held": b_held,
        "c": c,
        "gain": gain,
        "gains": gains,
        "innovation_cov": s,
        "innovation_covs": covs,
    }


def speed_ceiling(model: mujoco.MjModel, leg: float, dt: float, cfg: EnvConfig, exact: bool = False) -> float:
    """How many times less the steady filter at `leg` errs in forward speed than the raw reading.

    The raw reading (wheel speeds plus gyro pitch rate) errs by the sensor noise itself; the
    filter's error is its steady posterior's, from the Riccati solution with this design's Q, or
    with no process noise at all (`exact`: a model exact to the last bit). Either is a ceiling
    of what an episode shows: the pendulum's unstable pole amplifies each step's error faster
    than the noisy readings average it away (scripts/estimator_floor.py prints them per leg).
    """
    d, p = design_at(model, leg, dt, cfg), params_at(model, leg)
    n = cfg.obs_noise
    raw = p.wheel_radius * np.sqrt(n["wheel_speed"] ** 2 / 2 + n["gyro"] ** 2)
    q = 1e-12 * np.eye(6) if exact else process_noise(cfg, p, d["b_now"] + d["b_held"], dt)
    ad, c, r = d["ad"], d["c"], measurement_noise(cfg)
    prior = scipy.linalg.solve_discrete_are(ad.T, c.T, q, r)
    post = prior - prior @ c.T @ np.linalg.solve(c @ prior @ c.T + r, c @ prior)
    return float(raw / np.sqrt(post[3, 3]))


@dataclasses.dataclass(frozen=True)
class FilteredLQR:
    """Estimator + LQR + held legs: obs [..., OBS_SIZE] and filter state [..., STATE_SIZE] ->
    (action [..., 4], next filter state). `initial_state` starts an episode."""

    lqr: LQRPolicy
    legs: np.ndarray  # [n] the LQR's leg grid
    table: np.ndarray  # [n, 36 + 12 + 12 + 42]: Ad, B_now, B_held, L (row-major) per grid point
    c: np.ndarray  # [7, 6]
    s_inv: np.ndarray  # [RESTART_STEPS + 1, 7, 7]: inverse innovation covariances (C P C^T + R)^-1
    # per update since the (re)start (the last: steady state), mid-grid
    first: np.ndarray  # [6, 7]: the first estimate, least squares in R's metric (C^T R^-1 C)^-1 C^T R^-1
    leash: tuple[float, float]  # the references' leash (position m, heading rad)
    leg_offset: float  # leg action added to the height command: the servos' sag over leg_half
    ctrl_dt: float
    feedforward: np.ndarray  # [2, 2] wheel torques per (speed, yaw rate) command: damping_feedforward
    state_size: int = STATE_SIZE

    @classmethod
    def build(cls, model: mujoco.MjModel, ctrl_dt: float, cfg: EnvConfig | None = None) -> FilteredLQR:
        """For env config `cfg` (default: balance's): its noise, pushes, randomization,
        latency and leash."""
        cfg = cfg or default_config("balance")
        lqr = LQRPolicy.build(
            model, ctrl_dt, FILTERED_TRACTION_MU, weights(FILTERED_DEVIATION, FILTERED_MAX_TORQUE)
        )
        legs = lqr.schedule.legs
        parts = [design_at(model, leg, ctrl_dt, cfg) for leg in legs]
        table = np.stack(
            [np.concatenate([d[k].ravel() for k in ("ad", "b_now", "b_held", "gains")]) for d in parts]
        )
        c, r_inv = parts[0]["c"], np.linalg.inv(measurement_noise(cfg))
        first = np.linalg.solve(c.T @ r_inv @ c, c.T @ r_inv)
        s_inv = np.linalg.inv(parts[len(parts) // 2]["innovation_covs"])
        pos, yaw = cfg.reference_leash
        ff = damping_feedforward(params_at(model, legs[0]))
        return cls(lqr, legs, table, c, s_inv, first, (pos, yaw), leg_sag(model) / lqr.leg_half, ctrl_dt, ff)

    @staticmethod
    def initial_state(xp, batch_shape: tuple[int, ...]):
        """The filter state of an episode's first step (the estimate starts from that measurement)."""
        return xp.zeros(tuple(batch_shape) + (STATE_SIZE,))

    def measure(self, xp, raw):
        """y [..., 7] (order MEASUREMENTS) from a raw observation."""
        s = obs_slices()
        z = measured_state(xp, raw, self.lqr.schedule.wheel_radius)
        wheels = raw[..., s["wheel_speed"]]
        return xp.stack(
            [z[..., 1], z[..., 4], z[..., 5], wheels[..., 0], wheels[..., 1], z[..., 0], z[..., 2]], axis=-1
        )

    def estimate(self, xp, obs, state):
        """(estimate z [..., 6], updates since the (re)start [...], raw observation): the filter's
        update on one observation."""
        s = obs_slices()
        raw = self.lqr.raw(xp, obs)
        y = self.measure(xp, raw)
        hat = grid_weights(xp, self.legs, self.lqr.leg(xp, raw))
        m = hat @ xp.asarray(self.table, dtype=hat.dtype)
        batch = m.shape[:-1]
        ad, b_now = m[..., :36].reshape(batch + (6, 6)), m[..., 36:48].reshape(batch + (6, 2))
        b_held = m[..., 48:60].reshape(batch + (6, 2))
        count = state[..., 8]
        pick = xp.arange(RESTART_STEPS + 1) == (xp.clip(count, 1, RESTART_STEPS + 1) - 1)[..., None]
        gains = m[..., 60:].reshape(batch + (RESTART_STEPS + 1, 42))
        gain = (pick[..., None] * gains).sum(axis=-2).reshape(batch + (6, 7))
        limit = self.lqr.schedule.torque_limit
        u_now, u_held = obs[..., s["last_action"]][..., :2] * limit, state[..., 6:8] * limit
        cmd = raw[..., s["command"]]
        zero = xp.zeros_like(cmd[..., 0])
        drift = xp.stack([-cmd[..., 0], zero, -cmd[..., 1], zero, zero, zero], axis=-1) * self.ctrl_dt
        prior = (
            (ad @ state[..., :6, None])[..., 0] + (b_now @ u_now[..., None])[..., 0]
            + (b_held @ u_held[..., None])[..., 0] + drift
        )  # fmt: skip
        pos = xp.clip(prior[..., 0], -self.leash[0], self.leash[0])
        yaw = xp.clip(sensors.wrap_angle(xp, prior[..., 2]), -self.leash[1], self.leash[1])
        prior = xp.concatenate([pos[..., None], prior[..., 1:2], yaw[..., None], prior[..., 3:]], axis=-1)
        innovation = y - (prior @ xp.asarray(self.c.T, dtype=prior.dtype))
        innovation = xp.concatenate(
            [innovation[..., :6], sensors.wrap_angle(xp, innovation[..., 6:])], axis=-1
        )
        post = prior + (gain @ innovation[..., None])[..., 0]
        first = y @ xp.asarray(self.first.T, dtype=y.dtype)
        s_inv = (pick[..., None, None] * xp.asarray(self.s_inv, dtype=y.dtype)).sum(axis=-3)
        surprise = ((innovation[..., None, :] @ s_inv)[..., 0, :] * innovation).sum(axis=-1)
        fresh = (count <= 0) | (surprise > GATE)
        count = xp.where(fresh, 1.0, xp.clip(count + 1.0, None, RESTART_STEPS + 1.0))
        return xp.where(fresh[..., None], first, post), count, raw

    def step(self, xp, obs, state):
        """(action [..., 4], next state): estimate, the LQR on the estimate, legs at the command + sag."""
        z, count, raw = self.estimate(xp, obs, state)
        action = self.lqr.actions(xp, obs, raw, z, self.leg_offset, self.feedforward)
        last = obs[..., obs_slices()["last_action"]][..., :2]
        return action, xp.concatenate([z, last, count[..., None]], axis=-1)


class StatefulController:
    """A FilteredLQR with its filter state kept inside: act(obs) -> action, reset(batch) per episode.

    A batch of another shape than the state's starts fresh, so a caller that never resets still
    gets a first step that starts from its measurement.
    """

    def __init__(self, policy: FilteredLQR, xp=np) -> None:
        self.policy, self.xp, self.state = policy, xp, None

    def reset(self, batch_size: int) -> None:
        """Start every one of `batch_size` episodes afresh."""
        self.state = self.policy.initial_state(self.xp, (batch_size,))

    def act(self, obs):
        obs = self.xp.asarray(obs, self.xp.float64 if self.xp is np else None)
        if self.state is None or self.state.shape[:-1] != obs.shape[:-1]:
            self.state = self.policy.initial_state(self.xp, obs.shape[:-1])
        action, self.state = self.policy.step(self.xp, obs, self.state)
        return action
