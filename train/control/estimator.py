"""`lqr-planar`, and the wheels of `lqr`: a Kalman filter and the gain-scheduled LQR with its own weights.

FilteredLQR is `lqr-planar`, legs held; `lqr` (train/control/full_lqr.py) is its wheels with the full
model's LQR on the legs.

- Estimator: discrete, at the control period, on the analytic model (envs/dynamics.py). State
  ESTIMATE: the robot's (pos_error, pitch, heading_error, v, pitch_rate, yaw_rate), the gyro's
  biases on pitch and yaw rate, and two constant loads (a COM offset, a slope); measurements
  MEASUREMENTS, the ones a policy gets; R from the env config's obs_noise, Q from the model's
  error, the config's randomization and the biases' and loads' random walks; the commanded
  torques enter `latency` late (delayed_input); gains scheduled over leg extension; the robot's
  states restart from the measurement on the first step and on a gated innovation (GATE,
  RESTART_STEPS), the biases and loads carried over.
- Regulator: train/control/lqr.py's LQR with FILTERED_DEVIATION / FILTERED_MAX_TORQUE on the
  estimate, about where the robot holds still under the estimated loads (`balance`: a pitch and
  wheel torques), a torque cap at FILTERED_TRACTION_MU, and the wheels' damping torque at the
  commanded speed and yaw rate (damping_feedforward).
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
from twowheel.envs.robot import Layout, Params, leg_sag, params_at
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
# The filter state: estimate [10] (ESTIMATE), the previous wheel actions [2], the starts again so
# far [1], the count [1] (0: an episode's first step).
STATE_SIZE = N_EST + 4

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


# FilteredLQR.table's columns per scheduled leg, row-major: (name, shape).
TABLE = (
    ("ad", (N_EST, N_EST)),
    ("b_now", (N_EST, 2)),
    ("b_held", (N_EST, 2)),
    ("gains", (SEQUENCE, N_EST, len(MEASUREMENTS))),
    ("balance", (3, 2)),
)


def table_parts(xp, m):
    """The interpolated table row m [..., columns] as {name: [..., *shape]} (TABLE's layout)."""
    out, i, batch = {}, 0, m.shape[:-1]
    for name, shape in TABLE:
        size = int(np.prod(shape))
        out[name] = m[..., i : i + size].reshape(batch + shape) if shape else m[..., i]
        i += size
    return out


@dataclasses.dataclass(frozen=True)
class FilteredLQR:
    """Estimator + LQR + held legs: obs [..., OBS_SIZE] and filter state [..., STATE_SIZE] ->
    (action [..., 4], next filter state). `initial_state` starts an episode."""

    lqr: LQRPolicy
    legs: np.ndarray  # [n] the LQR's leg grid
    table: np.ndarray  # [n, columns]: TABLE (Ad, B_now, B_held, L per update, balance) per grid point
    c: np.ndarray  # [7, 10]
    s_inv: np.ndarray  # [SEQUENCE, 7, 7]: inverse innovation covariances (C P C^T + R)^-1 per
    # update since the (re)start, as the gains (TABLE), mid-grid
    first: np.ndarray  # [6, 7]: the robot's states from one measurement less the carried biases,
    # least squares in R's metric (C^T R^-1 C)^-1 C^T R^-1 over them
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
        table = np.stack([np.concatenate([d[k].ravel() for k, _ in TABLE]) for d in parts])
        c, r_inv = parts[0]["c"], np.linalg.inv(measurement_noise(cfg))
        phys = c[:, :PHYSICAL]
        first = np.linalg.solve(phys.T @ r_inv @ phys, phys.T @ r_inv)
        s_inv = np.linalg.inv(parts[len(parts) // 2]["innovation_covs"])
        pos, yaw = cfg.reference_leash
        ff = damping_feedforward(params_at(model, legs[0]))
        return cls(lqr, legs, table, c, s_inv, first, (pos, yaw), leg_sag(model) / lqr.leg_half, ctrl_dt, ff)

    @staticmethod
    def initial_state(xp, batch_shape: tuple[int, ...]):
        """The filter state of an episode's first step (the estimate starts from that measurement,
        the biases and the loads from 0)."""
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
        """(estimate [..., 10] (order ESTIMATE), (starts again, count) [..., 2], raw observation,
        balance [..., 3, 2] at the leg): the filter's update on one observation."""
        s, n = obs_slices(), N_EST
        raw = self.lqr.raw(xp, obs)
        y = self.measure(xp, raw)
        hat = grid_weights(xp, self.legs, self.lqr.leg(xp, raw))
        m = table_parts(xp, hat @ xp.asarray(self.table, dtype=hat.dtype))
        count, again = state[..., n + 3], state[..., n + 2]
        pick = xp.arange(SEQUENCE) == (xp.clip(count, 1, SEQUENCE) - 1)[..., None]
        gain = (pick[..., None, None] * m["gains"]).sum(axis=-3)
        limit = self.lqr.schedule.torque_limit
        u_now, u_held = obs[..., s["last_action"]][..., :2] * limit, state[..., n : n + 2] * limit
        cmd = raw[..., s["command"]]
        zero = xp.zeros_like(cmd[..., 0])
        drift = [-cmd[..., 0], zero, -cmd[..., 1], *[zero] * (n - 3)]
        prior = (
            (m["ad"] @ state[..., :n, None])[..., 0] + (m["b_now"] @ u_now[..., None])[..., 0]
            + (m["b_held"] @ u_held[..., None])[..., 0] + xp.stack(drift, axis=-1) * self.ctrl_dt
        )  # fmt: skip
        pos = xp.clip(prior[..., 0], -self.leash[0], self.leash[0])
        yaw = xp.clip(sensors.wrap_angle(xp, prior[..., 2]), -self.leash[1], self.leash[1])
        prior = xp.concatenate([pos[..., None], prior[..., 1:2], yaw[..., None], prior[..., 3:]], axis=-1)
        c = xp.asarray(self.c, dtype=prior.dtype)
        innovation = y - prior @ c.T
        innovation = xp.concatenate(
            [innovation[..., :6], sensors.wrap_angle(xp, innovation[..., 6:])], axis=-1
        )
        s_inv = (pick[..., None, None] * xp.asarray(self.s_inv, dtype=y.dtype)).sum(axis=-3)
        surprise = ((innovation[..., None, :] @ s_inv)[..., 0, :] * innovation).sum(axis=-1)
        gated = surprise > GATE
        fresh = (count <= 0) | gated
        post = prior + (gain @ innovation[..., None])[..., 0]
        learn = (xp.abs(y[..., 0]) < LINEAR_PITCH) & (surprise < LEARN_GATE)
        post = xp.concatenate(
            [post[..., :PHYSICAL], xp.where(learn[..., None], post[..., AUGMENTED], prior[..., AUGMENTED])],
            axis=-1,
        )
        # A (re)start: the robot's states from this measurement, the gyro read less the biases
        # carried on; biases and loads carry on as predicted (the gated step teaches them nothing).
        # An episode's start, and a gate within the start's steps, drop the loads to 0 (what they
        # learned came from steps the model could not explain; the biases, read off the gyro
        # against the gravity reading, carry on) and start the start's steps, the latter
        # START_AGAIN times at most (then the restart's gains).
        start = count <= 0
        drop = start | (gated & (count > STEADY))
        anew = start | (drop & (again < START_AGAIN))
        again = xp.where(start, 0.0 * again, again + xp.where(anew, 1.0, 0.0))
        keep = xp.asarray(np.arange(N_EST)[AUGMENTED] < LOADS.start, dtype=prior.dtype)  # the biases
        carried = prior[..., AUGMENTED] * xp.where(drop[..., None], keep, 1.0 + 0.0 * keep)
        carried = xp.where(start[..., None], 0.0 * carried, carried)
        seen = y - carried @ c[:, AUGMENTED].T
        first = xp.concatenate([seen @ xp.asarray(self.first.T, dtype=y.dtype), carried], axis=-1)
        nxt = xp.where((count == STEADY) | (count == SEQUENCE), float(STEADY), count + 1.0)
        count = xp.where(fresh, xp.where(anew, STEADY + 1.0, 1.0), nxt)
        return xp.where(fresh[..., None], first, post), xp.stack([again, count], axis=-1), raw, m["balance"]

    def step(self, xp, obs, state):
        """(action [..., 4], next state): estimate, the LQR on the estimate about where the robot
        holds still under the loads (pitch and wheel torques), legs at the command + sag."""
        z, counts, raw, held = self.estimate(xp, obs, state)
        still = (held @ z[..., LOADS, None])[..., 0]  # [..., 3]: the pitch and wheel torques under the loads
        about = xp.concatenate([z[..., :1], z[..., 1:2] - still[..., :1], z[..., 2:PHYSICAL]], axis=-1)
        action = self.lqr.actions(xp, obs, raw, about, self.leg_offset, self.feedforward, still[..., 1:])
        last = obs[..., obs_slices()["last_action"]][..., :2]
        return action, xp.concatenate([z, last, counts], axis=-1)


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
