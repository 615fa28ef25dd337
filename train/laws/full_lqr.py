"""`lqr`: the planar filter and LQR on the wheels, and an LQR of the full model on the legs.

The full model (envs/full_dynamics.py) linearized about upright is block-diagonal: the wheel
torques move (x, pitch, yaw) and their rates, the leg targets move (height, roll) and theirs, and
neither pair reaches the other's accelerations (tests/test_full_dynamics.py: the leg-to-pitch
entries vanish at rest by symmetry; the planar block is envs/dynamics.py's). One LQR on the ten
states with block weights is therefore the two block designs: the wheels keep `lqr-planar`'s
(train/laws/estimator.py: Kalman filter, gain-scheduled LQR, damping feedforward), and the legs
get a discrete LQR with integral action on the legs' block, scheduled over height:

    leg targets = steady(h_ref) + feedforward(a_ref, h_ref', lateral acceleration)
                  - K(h) (h - h_ref, roll - roll_ref, h', roll', integrals of both errors)

- Height reference: the command shaped into a critically damped move whose acceleration is
  bounded, up and down apart (HEIGHT_ACCEL_UP / _DOWN): lowering at a means the floor carries
  m (g - a), and the wheels' traction with it. The feedforward is the model's: the servo targets
  that give that acceleration at that rate (B of the height row), plus the servos' static sag.
- Roll is held against gravity, so a side slope is levelled by the legs (the integral carries
  the slope's leg difference), and leans into a turn: roll_ref = -atan(v w / g) from the filter's
  speed and yaw rate, the lean at which gravity and the centrifugal force sum along the body's
  axis, with the legs' steady difference at that lean and turn as feedforward (steady_inputs).
- Roll estimate: the gravity direction's roll, complementary-filtered with the gyro's roll rate
  (ROLL_BLEND) less its bias, which the same innovation teaches (ROLL_BIAS_GAIN); height and its
  rate from the leg drives' encoders.

Written over an array namespace like FilteredLQR: numpy, jax and torch run the same law.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import scipy.linalg

from ...envs import default_config, full_dynamics
from ...envs.config import EnvConfig
from ...envs.robot import LeggedParams, legged_params
from ...envs.task import obs_slices
from .estimator import FILTERED_DEVIATION, FILTERED_MAX_TORQUE, FilteredLQR
from .estimator import STATE_SIZE as PLANAR_STATE_SIZE
from .kalman import ESTIMATE
from .lqr import discretize, grid_weights, lqr_gain, weights

LEG_STATES = ("height", "roll", "height_rate", "roll_rate")  # of full_dynamics.STATE
GYRO_BIASES = slice(
    ESTIMATE.index("gyro_pitch_bias"), ESTIMATE.index("gyro_yaw_bias") + 1
)  # of the planar state
LEG_INPUTS = ("leg_target_L", "leg_target_R")  # of full_dynamics.INPUTS
# Bryson maxima of the legs' LQR: errors from the references (height, roll, their rates, the
# height error's integral) and each leg target's correction [m].
LEG_DEVIATION = {"height": 0.05, "roll": 0.03, "height_rate": 1.0, "roll_rate": 1.0, "height_integral": 0.01}
MAX_LEG_CORRECTION = 0.02
# The height reference (shaped): its acceleration bounds, and how fast it closes the last part.
HEIGHT_BANDWIDTH = 25.0  # 1/s
HEIGHT_ACCEL_UP = 15.0  # m/s^2, largest upward acceleration of the height reference
HEIGHT_ACCEL_DOWN = 4.0  # m/s^2, largest downward one: at 6 the unloaded wheels slipped
BRAKE_MARGIN = 0.8  # share of the braking bound a shaped reference plans with (the steps are discrete)
ROLL_BLEND = 0.04  # least share of the gravity roll in each step's roll estimate (~0.5 s at 50 Hz)
# The gyro's roll-rate bias, learned from what the gravity roll keeps taking back of the gyro's
# integral: b -= gain * innovation. At this gain the estimate's error (roll, bias) has a
# critically damped pair of poles at sqrt(1 - ROLL_BLEND) = 0.98 (~1 s): the pair's product is
# 1 - ROLL_BLEND whatever the gain, and a smaller one leaves a slow pole (at a tenth, 0.9987:
# 15 s). Unlearned, a bias b holds the estimate b dt (1 - ROLL_BLEND) / ROLL_BLEND off (2.7 deg
# at 0.1 rad/s, past FLOOR_BAND: the legs would level the body to it).
ROLL_BIAS_GAIN = (1 - np.sqrt(1 - ROLL_BLEND)) ** 2
# The floor's roll is latched: held until the roll estimate strays from it (and the legs' roll)
# by more than FLOOR_BAND, or by FLOOR_YOUNG_SIGMAS standard deviations of the estimate while it
# is young (at 3, one episode in ~30 latched a noise sample of its first steps); then it
# follows at FLOOR_BLEND a step (~0.2 s) until within FLOOR_SETTLED, and is held again. The noise
# of estimate and encoders (0.28 deg: the IMU's 0.02 gravity and 0.05 rad/s gyro noise, 0.75 mm
# per leg) then leaves the legs alone on flat ground, where held legs are exact (at 1.5 deg,
# level driving still set it off now and then), while a slope is levelled.
FLOOR_BAND = float(np.deg2rad(2.0))
FLOOR_YOUNG_SIGMAS = 5.0
FLOOR_SETTLED = float(np.deg2rad(0.1))
FLOOR_BLEND = 0.1
INTEGRAL_LIMIT = 0.05  # [m s] bound of the height error's integral
# The lean follows the commanded turn, shaped as the height (the estimate's speed and yaw rate
# leap when a bump restarts the filter, and a lean is a large move of the legs).
LEAN_BANDWIDTH = 10.0  # 1/s
LEAN_ACCEL = 5.0  # rad/s^2
# planar filter | roll estimate, its update count, floor roll, following (1) or held (0),
# height reference, its rate, the height error's integral, lean reference, its rate, the gyro's
# roll-rate bias
STATE_SIZE = PLANAR_STATE_SIZE + 10


def leg_block(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A [5, 5], B [5, 2]) of the legs' states LEG_STATES plus the height error's integral."""
    rows = [full_dynamics.STATE.index(s) for s in LEG_STATES]
    cols = [full_dynamics.INPUTS.index(s) for s in LEG_INPUTS]
    a_aug = np.zeros((5, 5))
    a_aug[:4, :4] = a[np.ix_(rows, rows)]
    a_aug[4, 0] = 1.0  # d/dt of the integral: the height error
    b_aug = np.zeros((5, 2))
    b_aug[:4] = b[np.ix_(rows, cols)]
    return a_aug, b_aug


def leg_gain(a: np.ndarray, b: np.ndarray, dt: float) -> np.ndarray:
    """K [2, 5] of the legs' discrete LQR (ZOH at `dt`) with integral action, LEG_DEVIATION weights."""
    ad, bd = discretize(*leg_block(a, b), dt)
    q = np.diag([1 / v**2 for v in LEG_DEVIATION.values()])
    r = np.eye(2) / MAX_LEG_CORRECTION**2
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    return np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)


@dataclasses.dataclass(frozen=True)
class LegDesign:
    """The legs' LQR at one height: gain, the model's height row, steady targets, turn load transfer."""

    gain: np.ndarray  # [2, 5]
    steady: float  # each leg's target standing still at this height [m]
    accel_gain: float  # height acceleration per metre of both targets [1/s^2]
    rate_damping: float  # height acceleration per unit height rate [1/s]
    load_transfer: float  # target difference L - R beyond the lean's legs, per unit v w [s^2]

    @classmethod
    def at(cls, p: LeggedParams, height: float, dt: float) -> LegDesign:
        a, b = full_dynamics.linearize(p, height)
        _, level = full_dynamics.steady_inputs(p, height)
        lateral = 0.5  # m/s^2: a turn's steady targets are linear in v w well beyond the suite's
        lean = -np.arctan(lateral / p.g)
        _, turn = full_dynamics.steady_inputs(p, height, 0.5, lateral / 0.5, lean)
        row = full_dynamics.STATE.index("height_rate")
        return cls(
            leg_gain(a, b, dt),
            float(level[2]),
            float(b[row, 2] + b[row, 3]),
            float(a[row, row]),
            float((turn[2] - turn[3] - p.track_width * np.tan(lean)) / lateral),
        )


def joint_design(p: LeggedParams, height: float, dt: float) -> dict[str, np.ndarray]:
    """`lqr`'s LQR as one law on the full model at `height`: A [10, 10], B [10, 4] (order
    full_dynamics.STATE, INPUTS), K [4, 11] (the states and the height error's integral) and the
    closed loop's poles (z-plane, the roll feedback on). K is block-diagonal as A and B are: the
    wheels' rows are lqr-planar's design (its weights) on the planar block, the legs' leg_gain."""
    a, b = full_dynamics.linearize(p, height)
    planar = [full_dynamics.STATE.index(s) for s in ("x", "pitch", "yaw", "v", "pitch_rate", "yaw_rate")]
    legs = [full_dynamics.STATE.index(s) for s in LEG_STATES]
    k = np.zeros((4, 11))
    q_r = weights(FILTERED_DEVIATION, FILTERED_MAX_TORQUE)
    k[np.ix_([0, 1], planar)] = lqr_gain(a[np.ix_(planar, planar)], b[np.ix_(planar, [0, 1])], dt, q_r)
    k[np.ix_([2, 3], [*legs, 10])] = leg_gain(a, b, dt)
    a_aug, b_aug = np.zeros((11, 11)), np.zeros((11, 4))
    a_aug[:10, :10], b_aug[:10] = a, b
    a_aug[10, full_dynamics.STATE.index("height")] = 1.0
    ad, bd = discretize(a_aug, b_aug, dt)
    return {"A": a, "B": b, "K": k, "poles": np.linalg.eigvals(ad - bd @ k)}


def shaped(xp, ref, rate, goal, bandwidth: float, accel_down: float, accel_up: float, dt: float):
    """(ref, rate, accel) one step on towards `goal`: as fast as the bounded accelerations allow
    without overshoot, the rate at most what can still brake to a stop at the goal (BRAKE_MARGIN
    of the opposite bound) and `bandwidth` times the distance left (the approach's last part)."""
    error = goal - ref
    brake = xp.where(error > 0, accel_down, accel_up)  # what stops a move up is a downward acceleration
    speed = xp.minimum(xp.sqrt(2 * BRAKE_MARGIN * brake * xp.abs(error)), bandwidth * xp.abs(error))
    accel = xp.clip((xp.sign(error) * speed - rate) / dt, -accel_down, accel_up)
    rate = rate + accel * dt
    return ref + rate * dt, rate, accel


@dataclasses.dataclass(frozen=True)
class FullLQR:
    """lqr-planar's wheels + the legs' LQR: obs [..., OBS_SIZE] and state [..., STATE_SIZE] ->
    (action [..., 4], next state); zeros start an episode."""

    planar: FilteredLQR
    table: np.ndarray  # [n, 14] per height: K [2, 5], steady, accel_gain, rate_damping, load_transfer
    g: float
    track_width: float
    roll_noise: float  # std of the gravity direction's roll reading [rad]: the env's obs_noise
    ctrl_dt: float
    state_size: int = STATE_SIZE

    @classmethod
    def build(cls, model: mujoco.MjModel, ctrl_dt: float, cfg: EnvConfig | None = None) -> FullLQR:
        """For env config `cfg` (default: balance's), designed on the MJCF's full model."""
        cfg = cfg or default_config("balance")
        planar = FilteredLQR.build(model, ctrl_dt, cfg)
        p = legged_params(model)
        designs = [LegDesign.at(p, float(h), ctrl_dt) for h in planar.legs]
        table = np.stack(
            [
                np.concatenate([d.gain.ravel(), [d.steady, d.accel_gain, d.rate_damping, d.load_transfer]])
                for d in designs
            ]
        )
        return cls(planar, table, p.g, p.track_width, cfg.obs_noise["gravity"], ctrl_dt)

    @staticmethod
    def initial_state(xp, batch_shape: tuple[int, ...]):
        """The state of an episode's first step (every estimate starts from that measurement)."""
        return xp.zeros(tuple(batch_shape) + (STATE_SIZE,))

    def step(self, xp, obs, state):
        """(action [..., 4], next state): the planar wheels, the legs' LQR on roll and height."""
        s, lqr, dt = obs_slices(), self.planar.lqr, self.ctrl_dt
        planar_action, planar_state = self.planar.step(xp, obs, state[..., :PLANAR_STATE_SIZE])
        fresh = state[..., PLANAR_STATE_SIZE - 1] <= 0  # the planar filter's first update
        own = state[..., PLANAR_STATE_SIZE:]
        raw = lqr.raw(xp, obs)
        grav, gyro = raw[..., s["gravity"]], raw[..., s["gyro"]]
        legs = lqr.leg_mid + lqr.leg_half * raw[..., s["leg_pos"]]
        height, height_rate = legs.mean(axis=-1), raw[..., s["leg_vel"]].mean(axis=-1)
        # Roll: the floor's (latched; from gravity, the gyro between its noisy readings, less the
        # legs') plus the legs' own, tan = (d_L - d_R) / d (from the encoders, fast and exact).
        seen = xp.arctan2(-grav[..., 1], -grav[..., 2])
        count = xp.where(fresh, 1.0, xp.clip(own[..., 1] + 1.0, None, 1 / ROLL_BLEND))
        # The roll rate from the body rates (ZYX angles), each less its bias (pitch and yaw: the
        # planar filter's): in a turn the gyro's x alone misses yaw rate x sin(pitch).
        pitch, last, bias = planar_state[..., 1], own[..., 0], own[..., 9]
        rates = planar_state[..., GYRO_BIASES]
        pitch_rate, yaw_rate = gyro[..., 1] - rates[..., 0], gyro[..., 2] - rates[..., 1]
        roll_rate = (
            gyro[..., 0] - bias + (pitch_rate * xp.sin(last) + yaw_rate * xp.cos(last)) * xp.tan(pitch)
        )
        roll_est = last + roll_rate * dt
        innovation = seen - roll_est
        bias = xp.where(fresh, 0.0 * seen, bias - ROLL_BIAS_GAIN * innovation / dt)
        roll_est = xp.where(fresh, seen, roll_est + innovation / count)
        leg_roll = xp.arctan((legs[..., 0] - legs[..., 1]) / self.track_width)
        floor = xp.where(fresh, 0.0 * seen, own[..., 2])  # an episode starts on level ground
        surprise = roll_est - leg_roll - floor
        band = xp.clip(FLOOR_YOUNG_SIGMAS * self.roll_noise / xp.sqrt(count), FLOOR_BAND, None)
        follow = ((own[..., 3] > 0) & ~fresh) | (xp.abs(surprise) > band)
        follow = follow & (xp.abs(surprise) > FLOOR_SETTLED)
        floor = floor + xp.where(follow, FLOOR_BLEND * surprise, 0.0 * surprise)
        # References: roll at the commanded turn's lean, height at the command, both shaped from
        # where the episode starts (a step would jolt the body off its wheels).
        cmd = raw[..., s["command"]]
        zero = 0.0 * roll_est
        lean = -xp.arctan(cmd[..., 0] * cmd[..., 1] / self.g)
        roll_ref, roll_ref_rate, _ = shaped(
            xp, xp.where(fresh, zero, own[..., 7]), xp.where(fresh, zero, own[..., 8]), lean,
            LEAN_BANDWIDTH, LEAN_ACCEL, LEAN_ACCEL, dt,
        )  # fmt: skip
        lateral = -self.g * xp.tan(roll_ref)
        command = lqr.leg_mid + lqr.leg_half * cmd[..., 2]
        href, href_rate, accel = shaped(
            xp, xp.where(fresh, height, own[..., 4]), xp.where(fresh, zero, own[..., 5]), command,
            HEIGHT_BANDWIDTH, HEIGHT_ACCEL_DOWN, HEIGHT_ACCEL_UP, dt,
        )  # fmt: skip
        m = grid_weights(xp, self.planar.legs, href) @ xp.asarray(self.table, dtype=raw.dtype)
        gain = m[..., :10].reshape(m.shape[:-1] + (2, 5))
        steady, accel_gain, damping, load_transfer = m[..., 10], m[..., 11], m[..., 12], m[..., 13]
        integral = xp.where(fresh, zero, own[..., 6]) + (height - href) * dt
        integral = xp.clip(integral, -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
        # The roll feedback runs while the floor estimate follows (a slope, a push): on held
        # ground it would only pass the roll estimate's noise to the legs (0.13 deg of roll on
        # flat ground against 0.04 held).
        on = xp.where(follow, 1.0, 0.0)
        x = xp.stack(
            [
                height - href,
                on * (roll_est - roll_ref),
                height_rate - href_rate,
                on * (roll_rate - roll_ref_rate),
                integral,
            ],
            axis=-1,
        )
        # Feedforward: the model's targets for the height reference's acceleration at its rate, and
        # the leg difference that puts the body at the roll reference on this floor.
        mean = steady + (accel - damping * href_rate) / accel_gain
        half = 0.5 * (self.track_width * xp.tan(roll_ref - floor) + load_transfer * lateral)
        target = xp.stack([mean + half, mean - half], axis=-1) - (gain @ x[..., None])[..., 0]
        leg_action = xp.clip((target - lqr.leg_mid) / lqr.leg_half, -1.0, 1.0)
        own = xp.stack(
            [roll_est, count, floor, on, href, href_rate, integral, roll_ref, roll_ref_rate, bias],
            axis=-1,
        )
        return (
            xp.concatenate([planar_action[..., :2], leg_action], axis=-1),
            xp.concatenate([planar_state, own], axis=-1),
        )
