"""`lqr-planar`, and the wheels of `lqr`: a Kalman filter and the gain-scheduled LQR with its own weights.

FilteredLQR is `lqr-planar`, legs held; `lqr` (train/laws/full_lqr.py) is its wheels with the full
model's LQR on the legs.

- Estimator: the Kalman filter of train/laws/kalman.py (the robot's states, the gyro's biases,
  two constant loads), gains scheduled over leg extension; the robot's states restart from the
  measurement on the first step and on a gated innovation (GATE, RESTART_STEPS), the biases and
  loads carried over.
- Regulator: train/laws/lqr.py's LQR with FILTERED_DEVIATION / FILTERED_MAX_TORQUE on the
  estimate, about where the robot holds still under the estimated loads (`balance`: a pitch and
  wheel torques), a torque cap at FILTERED_TRACTION_MU, and the wheels' damping torque at the
  commanded speed and yaw rate (damping_feedforward).
- Legs: the command plus the servos' sag under load (envs.robot.leg_sag).

The law is written once over an array namespace: numpy for C MuJoCo, jax for MJX, torch for the
export (train/laws/lqr_torch.py). Design, tuning and the ablation: docs/lqr.md.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from ...envs import default_config, sensors
from ...envs.config import EnvConfig
from ...envs.robot import Params, leg_sag, params_at
from ...envs.task import obs_slices
from .kalman import (
    AUGMENTED,
    GATE,
    LEARN_GATE,
    LINEAR_PITCH,
    LOADS,
    MEASUREMENTS,
    N_EST,
    PHYSICAL,
    SEQUENCE,
    START_AGAIN,
    STEADY,
    design_at,
    measurement_noise,
)
from .lqr import (
    LQRPolicy,
    grid_weights,
    measured_state,
    weights,
)

# The filter state: estimate [10] (ESTIMATE), the previous wheel actions [2], the starts again so
# far [1], the count [1] (0: an episode's first step).
STATE_SIZE = N_EST + 4

# The LQR of the full controller, Bryson maxima as train/laws/lqr.py's. The raw LQR's weights are set by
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


def damping_feedforward(p: Params) -> np.ndarray:
    """[2, 2]: the wheel torques (L, R) per unit (speed, yaw rate) command that the wheels' viscous
    damping takes at that steady motion, wheel rates (v -+ yaw_rate d / 2) / r."""
    k, half = p.wheel_damping / p.wheel_radius, p.track_width / 2
    return np.array([[k, -k * half], [k, k * half]])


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
