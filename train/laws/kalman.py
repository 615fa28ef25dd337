"""The Kalman filter of `lqr` and `lqr-planar` (train/laws/estimator.py): its model, noise and gains.

State ESTIMATE: the robot's (pos_error, pitch, heading_error, v, pitch_rate, yaw_rate), the gyro's
biases on pitch and yaw rate, and two constant loads (a COM offset, a slope); measurements
MEASUREMENTS, the ones a policy gets. `design_at` discretizes the analytic model (envs/dynamics.py)
with the loads at the control period, the commanded torques entering `latency` late
(delayed_input); R is the env config's obs_noise, Q the model's own error, the config's
randomization and the biases' and loads' random walks; the gains come from the Riccati solution,
and step by step after a (re)start. Design and tuning: docs/lqr.md.
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.linalg

from ...envs import dynamics
from ...envs.config import EnvConfig
from ...envs.robot import Layout, Params, params_at
from .lqr import MAX_TORQUE, discretize

MEASUREMENTS = ("pitch", "gyro_pitch", "gyro_yaw", "wheel_L", "wheel_R", "pos_error", "heading_error")
PHYSICAL = len(dynamics.STATE)  # the robot's states, first in the estimate
# The estimate: the robot's states (dynamics.STATE), the gyro's biases on its pitch and yaw rates
# [rad/s], and two constant loads, all constants of an episode modelled as slow random walks:
# - com_offset [m]: the base's COM forward of where the model has it. It adds m_base g dx to
#   gravity's generalized force on the pitch coordinate (at rest, on nothing else), whatever the
#   leg extension, so its walk need not move when the legs do.
# - floor_slope: the sine of the floor's fall ahead (uphill < 0), gravity's M g sin along the
#   floor on the whole robot (mass M), a generalized force on the travel coordinate.
# Together they are any constant load in the pitch plane. The robot balances, wheels still, at the
# pitch and wheel torques of `balance` (FilteredLQR.step regulates about there): a COM offset
# leans the body until its COM is over the axle, the wheels free; a slope leans it further and
# brakes the wheels. The filter tells the loads from the gyro's bias because they accelerate the
# body (the gravity reading and the wheels see pitch and speed change; a bias changes only the
# gyro's reading), and from each other by how the body and the wheels share that acceleration. The
# usual integral action, a constant wheel torque, is neither: a COM offset leans the robot still on
# torque-free wheels.
ESTIMATE = (*dynamics.STATE, "gyro_pitch_bias", "gyro_yaw_bias", "com_offset", "floor_slope")
N_EST = len(ESTIMATE)
AUGMENTED = slice(PHYSICAL, N_EST)  # the biases and the loads
LOADS = slice(ESTIMATE.index("com_offset"), N_EST)
GYRO_BIAS_FLOOR = 0.02  # rad/s: the least |bias| per gyro axis the design assumes, so the biases adapt
COM_SHIFT_FLOOR = 0.01  # m: the least COM offset the design assumes, so its estimate adapts
# The least slope the design assumes, so its estimate adapts. At 10 deg (the suite's ramps)
# standing pitch RMS rose 0.20 -> 0.25 deg (8 s, 8 seeds); at 5, to 0.22, and the suite's 10 deg
# ramps are still learned.
SLOPE_FLOOR_DEG = 5.0
# The random walks: each reaches its prior spread (prior_spread) in this time. The biases' walk is
# fast, so a bias beyond the spread (0.1 rad/s on the default config's 0.02 floor) is learned in
# ~2 s. The loads are learned at an episode's start (START_STEPS) and are constants after it: a
# faster walk passes more of the model's own error into them and from there into pitch and speed
# (the slope's most: steady speed ratio at 0.075 m 2.06x at 100 s, 2.72x at 10^6 s, 2.88x
# without either load).
BIAS_WALK_S = 1.0
COM_WALK_S = 100.0
SLOPE_WALK_S = 1e6
# The biases and the loads learn only from steps the linear model explains: the gravity reading's
# pitch within LINEAR_PITCH (beyond it the pendulum's own nonlinearity would pass for a load) and
# the normalized innovation within the 99% point of chi-square with 7 degrees of freedom.
LINEAR_PITCH = float(np.deg2rad(10.0))
LEARN_GATE = 18.5
# Innovation gate: the 99.9% point of chi-square with 7 degrees of freedom. A normalized innovation
# beyond it is what the Gaussian model cannot explain (a push, a bump, a large tilt far from the
# linearization): the robot's states restart from that measurement, as at an episode start; the
# biases and the loads carry on (within the episode's start they drop to 0: START_AGAIN).
GATE = 24.3
# Steps after a (re)start that use the time-varying Kalman gains (design_at) before the steady one:
# after a gated restart (the biases and loads at the steady filter's covariance), and after an
# episode's start (at their prior spread; 2 s: after 0.5 s the loads were too rough to hold the
# robot's place, COM +2 cm drifting 0.25 m in 8 s against 0.07).
RESTART_STEPS = 25
START_STEPS = 100
# The gains in the order the state's count (its index + 1) walks them: after a gated restart
# (RESTART_STEPS of them), the steady one (STEADY), then after an episode's start (START_STEPS,
# back to STEADY at their end).
STEADY = RESTART_STEPS + 1
SEQUENCE = STEADY + START_STEPS
# A gate within the start's steps drops the loads to 0 and starts those steps again, up
# to this many times an episode (a 4 cm COM offset on a 10 deg start is gated while it is learned:
# never starting again, it drifted 0.9 m in 6 s; 3 times, 0.3), then goes on with the restart's
# gains (a latency 4x the design's gated up to 200 times in 8 s: relearning from the prior spread
# every time, standing pitch RMS 0.5-0.9 deg against 0.3).
START_AGAIN = 3


def stiffness(p: Params) -> float:
    """The gravity torque per radian of pitch about the axle, m_B g l [N m / rad]."""
    return p.body_mass * p.g * p.com_height


def load_forces(p: Params, base_mass: float) -> tuple[float, float]:
    """Generalized force per unit load (order ESTIMATE[LOADS]): on the pitch coordinate per metre
    of COM offset (m_base g [N]), on the travel coordinate per unit slope (M g [N])."""
    return base_mass * p.g, (p.body_mass + 2 * p.wheel_mass) * p.g


def augmented_model(p: Params, base_mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous A [10, 10] and B [10, 2] of the estimate (order ESTIMATE): the analytic model, the
    loads as generalized forces (load_forces), biases and loads constant.

    With M0 the mass matrix at rest, A's pitch column is M0^-1 (0, m_B g l, 0) (at rest gravity acts
    on the pitch coordinate alone) and B's columns M0^-1 (1/r, -1, -+d/2r): a torque on the pitch
    coordinate enters as M0^-1 (0, 1, 0), the pitch column over the stiffness; a force on the travel
    coordinate as M0^-1 (1, 0, 0), both wheels' columns times r/2 less what their reaction does to
    the pitch, r times the torque's column.
    """
    a, b = dynamics.linearize(p)
    a_aug, b_aug = np.zeros((N_EST, N_EST)), np.zeros((N_EST, 2))
    a_aug[:PHYSICAL, :PHYSICAL], b_aug[:PHYSICAL] = a, b
    torque = a[:, 1] / stiffness(p)
    force = p.wheel_radius * (b.sum(axis=1) / 2 + torque)
    com, slope = load_forces(p, base_mass)
    a_aug[:PHYSICAL, ESTIMATE.index("com_offset")] = com * torque
    a_aug[:PHYSICAL, ESTIMATE.index("floor_slope")] = slope * force
    return a_aug, b_aug


def balance(p: Params, base_mass: float) -> np.ndarray:
    """[3, 2]: where the robot holds still under the loads (order ESTIMATE[LOADS]): its pitch and
    the wheel torques (L, R), per unit load (A z + B u = 0 with pitch, u and the loads)."""
    r, k = p.wheel_radius, stiffness(p)
    com, slope = load_forces(p, base_mass)
    return np.array([[-com / k, -r * slope / k], [0.0, -r * slope / 2], [0.0, -r * slope / 2]])


def measurement_matrix(p: Params) -> np.ndarray:
    """C [7, 10]: y = C z, order MEASUREMENTS and ESTIMATE (the gyro reads rate plus bias)."""
    r, half = p.wheel_radius, p.track_width / 2
    c = np.zeros((len(MEASUREMENTS), len(ESTIMATE)))
    c[0, 1] = c[1, 4] = c[2, 5] = c[5, 0] = c[6, 2] = 1.0
    c[1, ESTIMATE.index("gyro_pitch_bias")] = c[2, ESTIMATE.index("gyro_yaw_bias")] = 1.0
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


def prior_spread(cfg: EnvConfig) -> np.ndarray:
    """Std [4] of the biases and the loads over the episodes (order ESTIMATE[AUGMENTED]).

    The env draws each gyro axis's bias U(-gyro_bias, gyro_bias), the base's COM U(-com_shift,
    com_shift) along x and a slope U(0, slope_deg), std max / sqrt(3); floors (GYRO_BIAS_FLOOR,
    COM_SHIFT_FLOOR, SLOPE_FLOOR_DEG) keep every walk alive on a config that draws none.
    """
    bias = max(float(getattr(cfg, "gyro_bias", 0.0)), GYRO_BIAS_FLOOR)
    slope = np.sin(np.deg2rad(max(cfg.slope_deg, SLOPE_FLOOR_DEG)))
    return np.array([bias, bias, max(cfg.com_shift, COM_SHIFT_FLOOR), slope]) / np.sqrt(3)


def process_noise(cfg: EnvConfig, b_d: np.ndarray, dt: float) -> np.ndarray:
    """Q [10, 10] per control period: what moves the robot, or the gyro's bias, that the model does not know.

    - MODEL_ERROR, the model's own one-step error, white.
    - Motor strength U(lo, hi): a torque error of its spread around 1 at the LQR's typical torque
      (MAX_TORQUE) through B_d. Constant in an episode, so it enters as a random walk that reaches
      its std over one episode (variance x dt / episode_s per period), not as white noise of that
      std every period.
    - The gyro biases and the loads, states of the estimate: random walks that reach their prior
      spread (prior_spread) in BIAS_WALK_S, COM_WALK_S and SLOPE_WALK_S.
    - Pushes are left out: rare impulses (U(0, push_speed) every push_interval_s) that, spread as
      white noise, give 0.013 m/s per period, the wheel-speed noise itself, and the filter would
      not filter speed at all. The filter recovers from a kick at its own bandwidth (the push
      scenarios of the eval suite measure it).
    """
    share = dt / cfg.episode_s
    lo, hi = cfg.motor_strength
    strength = ((hi - lo) ** 2 / 12 + ((lo + hi) / 2 - 1) ** 2) * MAX_TORQUE**2 * share
    q = strength * b_d @ b_d.T
    q[:PHYSICAL, :PHYSICAL] += np.diag(np.square(MODEL_ERROR))
    walk = dt / np.array([BIAS_WALK_S, BIAS_WALK_S, COM_WALK_S, SLOPE_WALK_S])
    q[AUGMENTED, AUGMENTED] += np.diag(np.square(prior_spread(cfg)) * walk)
    return q


def delayed_input(a: np.ndarray, b: np.ndarray, dt: float, delay: float) -> tuple[np.ndarray, ...]:
    """(Ad, B_now, B_held): z+ = Ad z + B_now u_k + B_held u_(k-1), u_(k-1) held for `delay` first."""
    ad_delay, bd_delay = discretize(a, b, delay)
    ad_rest, bd_rest = discretize(a, b, dt - delay)
    return ad_rest @ ad_delay, bd_rest, ad_rest @ bd_delay


def estimator_poles(ad: np.ndarray, c: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Eigenvalues of the estimate's error dynamics, (I - L C) Ad (z-plane)."""
    return np.linalg.eigvals((np.eye(len(ad)) - gain @ c) @ ad)


def observability(ad: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The observability matrix [C; C Ad; ...; C Ad^(n-1)] of (Ad, C)."""
    rows, block = [], c
    for _ in range(len(ad)):
        rows.append(block)
        block = block @ ad
    return np.concatenate(rows)


def base_mass(model: mujoco.MjModel) -> float:
    """The base body's mass [kg], the body whose COM the env shifts."""
    return float(model.body_mass[Layout.of(model).base_body])


def kalman_sequence(
    ad: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray, post: np.ndarray, steps: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(Kalman gains, innovation covariances) of `steps` updates from posterior covariance `post`."""
    gains, covs = [], []
    for _ in range(steps):
        prior = ad @ post @ ad.T + q
        covs.append(c @ prior @ c.T + r)
        gains.append(prior @ c.T @ np.linalg.inv(covs[-1]))
        post = (np.eye(len(ad)) - gains[-1] @ c) @ prior
    return gains, covs


def design_at(model: mujoco.MjModel, leg: float, dt: float, cfg: EnvConfig) -> dict[str, np.ndarray]:
    """The estimator at one leg extension: Ad, B_now, B_held, C, Q, the steady gain L and its
    innovation covariance, the gains and innovation covariances in SEQUENCE's order, and the
    balance."""
    p = params_at(model, leg)
    mass = base_mass(model)
    a, b = augmented_model(p, mass)
    delay = cfg.latency_substeps_max / 2 * model.opt.timestep  # the mean of the env's latency
    ad, b_now, b_held = delayed_input(a, b, dt, delay)
    c = measurement_matrix(p)
    q, r = process_noise(cfg, b_now + b_held, dt), measurement_noise(cfg)
    cov = scipy.linalg.solve_discrete_are(ad.T, c.T, q, r)
    s = c @ cov @ c.T + r
    gain = cov @ c.T @ np.linalg.inv(s)
    # After a (re)start from one measurement the robot's states' covariance is the least-squares
    # one, (C^T R^-1 C)^-1 over them, far above the steady state: the Kalman gains from there, step
    # by step. The biases and the loads start an episode at their prior spread, and carry over a
    # gated restart at the steady filter's covariance: a push's aftermath, which the model knows
    # least, then teaches them no more than any other step. The gate judges each innovation by its
    # covariance at that step too.
    phys = c[:, :PHYSICAL]
    first = np.zeros_like(cov)
    first[:PHYSICAL, :PHYSICAL] = np.linalg.inv(phys.T @ np.linalg.inv(r) @ phys)
    restart, start = first.copy(), first.copy()
    restart[AUGMENTED, AUGMENTED] = (cov - gain @ s @ gain.T)[AUGMENTED, AUGMENTED]  # the steady posterior's
    start[AUGMENTED, AUGMENTED] = np.diag(np.square(prior_spread(cfg)))
    after_restart = kalman_sequence(ad, c, q, r, restart, RESTART_STEPS)
    after_start = kalman_sequence(ad, c, q, r, start, START_STEPS)
    gains = [*after_restart[0], gain, *after_start[0]]  # order SEQUENCE
    covs = [*after_restart[1], s, *after_start[1]]
    gains, covs = np.stack(gains), np.stack(covs)
    return {
        "ad": ad,
        "b_now": b_now,
        "b_held": b_held,
        "c": c,
        "q": q,
        "gain": gain,
        "gains": gains,
        "innovation_cov": s,
        "innovation_covs": covs,
        "balance": balance(p, mass),
    }


def speed_ceiling(model: mujoco.MjModel, leg: float, dt: float, cfg: EnvConfig, exact: bool = False) -> float:
    """How many times less the steady filter at `leg` errs in forward speed than the raw reading.

    The raw reading (wheel speeds plus gyro pitch rate) errs by the sensor noise itself; the
    filter's error is its steady posterior's, from the Riccati solution with this design's Q, or
    with no process noise at all (`exact`: a model exact to the last bit, no bias to learn). Either
    is a ceiling of what an episode shows: the pendulum's unstable pole amplifies each step's error
    faster than the noisy readings average it away (scripts/estimator_floor.py prints them per leg).
    """
    d, p = design_at(model, leg, dt, cfg), params_at(model, leg)
    n = cfg.obs_noise
    raw = p.wheel_radius * np.sqrt(n["wheel_speed"] ** 2 / 2 + n["gyro"] ** 2)
    q = 1e-12 * np.eye(len(ESTIMATE)) if exact else d["q"]
    ad, c, r = d["ad"], d["c"], measurement_noise(cfg)
    prior = scipy.linalg.solve_discrete_are(ad.T, c.T, q, r)
    post = prior - prior @ c.T @ np.linalg.solve(c @ prior @ c.T + r, c @ prior)
    return float(raw / np.sqrt(post[3, 3]))
