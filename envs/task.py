"""What every task shares, defined once for both simulators, and what a task is made of (`Task`).

Shared: the observation, the action map, resets, references, the sensors' reading, the true motion
the rewards read, and the step context (`Step`) a task's reward terms and termination take. A task
(envs/tasks/<name>.py) gives the rest: its default config, reward terms and scales, command
sampler, termination and eval scenarios; envs/rewards.py holds the terms tasks pick from.

Functions take `xp` (numpy or jax.numpy) and uniform/normal samples drawn by the caller, so the
MJX env (jax.random) and the Gymnasium env (numpy Generator) run the very same definitions; the
parity tests in tests/test_mjx_env.py prove it. Every function takes leading batch dims (`x[..., i]`,
stacks and reductions on the last axis): the MJX env calls them per env under jax.vmap, the C
MuJoCo batch (envs/cpu_batch.py) once for all of its envs, so numpy's per-call cost is paid once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import mujoco
import numpy as np

from . import sensors, terrain
from .arrays import written
from .config import EnvConfig
from .robot import Layout, leg_range, params_at

if TYPE_CHECKING:
    from .scenario import Suite

Array = Any

# Observation layout: (name, size). Travels with every exported policy.
OBS_FIELDS = (
    ("gravity", 3),  # IMU: gravity direction in the base frame
    ("gyro", 3),  # IMU: body rates [rad/s]
    ("wheel_speed", 2),  # encoders, L R [rad/s] relative to the legs
    ("leg_pos", 2),  # leg drives, L R, mapped to [-1, 1] over the travel
    ("leg_vel", 2),  # [m/s]
    ("pos_error", 1),  # odometry minus the commanded position [m], clipped to +-1
    ("heading_error", 1),  # IMU heading minus the commanded heading [rad], wrapped
    ("command", 3),  # forward speed [m/s], yaw rate [rad/s], height (leg target, [-1, 1])
    ("last_action", 4),
)
OBS_SIZE = sum(n for _, n in OBS_FIELDS)
# Every scaled entry is clipped to +-OBS_BOUND: far beyond what the robot reaches (gyro 400 rad/s,
# wheels 2000 rad/s), so it changes nothing but a blown-up state's numbers, and it gives the
# Gymnasium twins the finite observation Box that the ecosystem's checkers expect.
OBS_BOUND = 100.0
ACTIONS = ("wheel_L", "wheel_R", "leg_L", "leg_R")  # [-1, 1]: torque / limit, leg target over travel
# Per-field multiplier applied after offsets, so every entry is O(1) for the policy.
_OBS_SCALE = {"gyro": 0.25, "wheel_speed": 0.05, "leg_vel": 0.5, "pos_error": 2.0, "command": (1, 0.5, 1)}
RESET_UNIFORMS = 7  # pitch, pitch rate, speed, yaw, yaw rate, leg, latency
COMMAND_UNIFORMS = 4  # stand-still coin, speed, yaw rate, height


def obs_slices() -> dict[str, slice]:
    """Where each observation field sits in the vector."""
    out, i = {}, 0
    for name, n in OBS_FIELDS:
        out[name] = slice(i, i + n)
        i += n
    return out


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """Everything the task functions need, resolved from a config and the MjModel."""

    cfg: EnvConfig
    layout: Layout
    substeps: int
    wheel_radius: float
    track_width: float
    base_height0: float  # axle to base origin with the legs at 0 [m]
    torque_limit: float
    leg_lo: float
    leg_hi: float
    obs_scale: np.ndarray  # [OBS_SIZE]
    noise_std: np.ndarray  # [OBS_SIZE], in scaled units
    ctrl_order: np.ndarray  # [nu]: for each actuator (MJCF order), the index of its action in ACTIONS
    push_steps: int  # mean control steps between pushes (0: no pushes)
    delay_periods: int  # control periods of commands the actuation delay line holds (>= 1)
    command_steps: int  # control steps between command resamples (0: one command per episode)

    @classmethod
    def build(cls, cfg: EnvConfig, model: mujoco.MjModel) -> TaskSpec:
        lo, hi = leg_range(model)
        p = params_at(model, lo)
        scale = np.ones(OBS_SIZE)
        noise = np.zeros(OBS_SIZE)
        for name, sl in obs_slices().items():
            scale[sl] = _OBS_SCALE.get(name, 1.0)
            noise[sl] = cfg.obs_noise.get(name, 0.0) * scale[sl]
        layout = Layout.of(model)
        substeps = round(cfg.ctrl_dt / model.opt.timestep)
        return cls(
            cfg=cfg,
            layout=layout,
            substeps=substeps,
            wheel_radius=p.wheel_radius,
            track_width=p.track_width,
            base_height0=p.base_height - lo,
            torque_limit=p.torque_limit,
            leg_lo=lo,
            leg_hi=hi,
            obs_scale=scale,
            noise_std=noise,
            ctrl_order=np.argsort(np.concatenate([layout.wheel_act, layout.leg_act])),
            # at least one step: a period shorter than half a control step still means "push"
            push_steps=max(1, round(cfg.push_interval_s / cfg.ctrl_dt)) if cfg.push_interval_s else 0,
            command_steps=round(cfg.command_resample_s / cfg.ctrl_dt),
            delay_periods=max(1, -(-cfg.latency_substeps_max // substeps)),
        )

    @property
    def action_gain(self) -> np.ndarray:
        """[4] ctrl per unit action, in ACTIONS order: torque limit (wheels), half travel (legs)."""
        return np.array([self.torque_limit] * 2 + [self.leg_half] * 2)

    @property
    def action_offset(self) -> np.ndarray:
        """[4] ctrl at action 0, in ACTIONS order: no torque, legs at mid travel."""
        return np.array([0.0, 0.0, self.leg_mid, self.leg_mid])

    @property
    def leg_mid(self) -> float:
        return 0.5 * (self.leg_lo + self.leg_hi)

    @property
    def leg_half(self) -> float:
        return 0.5 * (self.leg_hi - self.leg_lo)


class Step(NamedTuple):
    """One control step as the observation, a task's reward terms and its termination read it
    (leading batch dims)."""

    xp: Any  # numpy or jax.numpy: the namespace of every array here
    spec: TaskSpec
    reading: sensors.Reading  # the sensors after the step's physics
    qpos: Array
    qvel: Array
    # a transition.Carry (transition imports this module), after the step: references advanced,
    # the step's action applied (clipped)
    carry: Any
    action: Array  # [..., 4] the step's action as the policy gave it (ACTIONS order, unclipped)
    previous_action: Array  # [..., 4] the step before's, as applied
    ground_speed: Array  # [...] the axle's true forward speed over the floor [m/s] (ground_speed)
    fell: Array | None = None  # [...] bool: the episode ends here; None while the termination decides


@dataclasses.dataclass(frozen=True)
class Task:
    """What makes a task that task, given by its one file (envs/tasks/<name>.py) and registered once."""

    config: EnvConfig  # its default env config: `config.task` names it, `config.reward_scales` weigh `terms`
    terms: Callable[[Step], dict[str, Array]]  # its unscaled reward terms by name, one per scale
    terminated: Callable[[Step], Array]  # [...] bool: its episode ends (a blown-up physics ends it too)
    # (xp, spec, u [..., COMMAND_UNIFORMS]) -> [..., 3] command, for resets and resamples (an
    # episode's first keeps the start's leg height where the config commands no motion: first_command)
    sample_command: Callable[[Any, TaskSpec, Array], Array]
    suites: tuple[Suite, ...]  # its eval suites; the first is its own: what its runs are evaluated on
    parity: tuple[str, ...] = ()  # the kinds of its own suite's scenarios a policy must match the LQR on
    robust_speed_step: float = 0.0  # [m/s] the robust suite's speed step for its controllers (0: none)

    @property
    def name(self) -> str:
        return self.config.task

    @property
    def own_suite(self) -> str:
        """The name of its own suite (its first): a run's final eval and the parity check run it."""
        return self.suites[0].name


def _lerp(lo, hi, u):
    return lo + (hi - lo) * u


def reset_state(xp, spec: TaskSpec, nq: int, nv: int, qpos0: Array, u: Array, down: Array):
    """(qpos, qvel, leg, latency) of a random start: tilted about the axle, rolling, turning.

    The tilt is against gravity (`down`, tilted on a slope); the wheels stand on the floor.
    """
    c = spec.cfg
    yaw = xp.pi * (2 * u[..., 3] - 1)
    pitch = xp.deg2rad(c.init_pitch_deg) * (2 * u[..., 0] - 1) + terrain.upright_pitch(xp, down, yaw)
    pitch_rate = c.init_pitch_rate * (2 * u[..., 1] - 1)
    speed = c.init_speed * (2 * u[..., 2] - 1)
    yaw_rate = c.init_yaw_rate * (2 * u[..., 4] - 1)
    leg = _lerp(c.leg_range[0], c.leg_range[1], u[..., 5])
    latency = xp.floor(u[..., 6] * (c.latency_substeps_max + 1 - 1e-6))

    h = spec.base_height0 + leg  # axle to base origin
    cy, sy, cp, sp_ = xp.cos(yaw), xp.sin(yaw), xp.cos(pitch), xp.sin(pitch)
    lay = spec.layout
    base = xp.stack([h * sp_ * cy, h * sp_ * sy, spec.wheel_radius + h * cp], axis=-1)
    # q = q_yaw * q_pitch (rotate about the heading's y axis, then about world z)
    quat = xp.stack(
        [
            xp.cos(yaw / 2) * xp.cos(pitch / 2),
            -xp.sin(yaw / 2) * xp.sin(pitch / 2),
            xp.cos(yaw / 2) * xp.sin(pitch / 2),
            xp.sin(yaw / 2) * xp.cos(pitch / 2),
        ],
        axis=-1,
    )
    fwd = speed + h * cp * pitch_rate  # base origin velocity, heading frame
    lin = xp.stack([fwd * cy, fwd * sy, -h * sp_ * pitch_rate], axis=-1)
    # Angular velocity in the base frame: R^T (pitch_rate * y_heading + yaw_rate * z_world).
    ang = xp.stack([-yaw_rate * sp_, pitch_rate, yaw_rate * cp], axis=-1)
    half = 0.5 * spec.track_width
    wheel_l = (speed - yaw_rate * half) / spec.wheel_radius - pitch_rate
    wheel_r = (speed + yaw_rate * half) / spec.wheel_radius - pitch_rate

    batch = yaw.shape
    qpos = written(
        xp.broadcast_to(qpos0, batch + (nq,)),
        [
            ((slice(0, 3),), base),
            ((slice(3, 7),), quat),
            ((lay.leg_qpos,), xp.stack([leg, leg], axis=-1)),
            ((lay.wheel_qpos,), xp.stack([-pitch, -pitch], axis=-1)),
        ],
    )
    qvel = written(
        xp.zeros(batch + (nv,)),
        [
            ((slice(0, 3),), lin),
            ((slice(3, 6),), ang),
            ((lay.wheel_qvel,), xp.stack([wheel_l, wheel_r], axis=-1)),
        ],
    )
    return qpos, qvel, leg, latency


def sample_command(xp, spec: TaskSpec, u: Array) -> Array:
    """[..., 3] command (speed, yaw rate, leg height in m); a share of commands is 'stand still'."""
    c = spec.cfg
    moving = u[..., 0] >= c.command_still_prob
    speed = xp.where(moving, c.command_speed * (2 * u[..., 1] - 1), 0.0)
    yaw_rate = xp.where(moving, c.command_yaw_rate * (2 * u[..., 2] - 1), 0.0)
    height = _lerp(c.leg_range[0], c.leg_range[1], u[..., 3])
    return xp.stack([speed, yaw_rate, height], axis=-1)


def first_command(xp, spec: TaskSpec, command: Array, leg: Array) -> Array:
    """The episode's first command: a task without motion commands (balance) holds its start height."""
    if spec.cfg.command_speed == 0 and spec.cfg.command_yaw_rate == 0:
        return xp.stack([command[..., 0], command[..., 1], leg], axis=-1)
    return command


def references(xp, spec: TaskSpec, s: sensors.Reading, pos_ref: Array, yaw_ref: Array, command: Array):
    """Commanded position and heading, advanced by one control period, kept on a leash of the robot's.

    The leash is anti-windup: a reference that runs ahead while the robot lags a speed step stores
    the whole lag, and a policy (or the LQR) acting on it must overshoot the commanded speed to pay
    it back. Kept within `reference_leash` of the odometry and heading, the error says "catch up",
    never "catch up by 2 m".
    """
    dt = spec.cfg.ctrl_dt
    pos_leash, yaw_leash = spec.cfg.reference_leash
    pos = xp.clip(pos_ref + command[..., 0] * dt, s.odometry - pos_leash, s.odometry + pos_leash)
    yaw_err = xp.clip(sensors.wrap_angle(xp, yaw_ref + command[..., 1] * dt - s.yaw), -yaw_leash, yaw_leash)
    return pos, sensors.wrap_angle(xp, s.yaw + yaw_err)


def read(xp, spec: TaskSpec, qpos: Array, qvel: Array, down: Array) -> sensors.Reading:
    """The step's sensor reading (attitude against gravity `down`), shared by observe, fallen, reward."""
    return sensors.read(xp, qpos, qvel, spec.layout, spec.wheel_radius, down)


def ground_speed(xp, spec: TaskSpec, s: sensors.Reading, qpos: Array, qvel: Array) -> Array:
    """True forward speed of the axle midpoint over the floor [m/s] ([...] of a batch): privileged.

    For reward and eval, never the policy: unlike the encoders' estimate (Reading.speed) it does
    not count a wheel spinning in the air as speed (docs/experiments.md E10). The axle sits `depth`
    below the base origin along the base's -z, so its velocity is the base's plus
    omega x (0, 0, -depth) and the legs' slide rate, rotated to the world (free-joint qvel: world
    linear, body angular); forward is along the heading, in the floor's plane.
    """
    lay = spec.layout
    depth = _axle_depth(spec, qpos)
    leg_rate = 0.5 * (qvel[..., lay.leg_qvel[0]] + qvel[..., lay.leg_qvel[1]])
    w = qvel[..., 3:6]
    rel = xp.stack([-depth * w[..., 1], depth * w[..., 0], -leg_rate], axis=-1)  # base frame
    v = qvel[..., 0:3] + (s.rotation @ rel[..., None])[..., 0]
    return _along_heading(xp, v, s.yaw)


def _axle_depth(spec: TaskSpec, qpos: Array) -> Array:
    """How far the axle midpoint sits below the base origin, along the base's -z [m]."""
    left, right = spec.layout.leg_qpos
    return spec.base_height0 + 0.5 * (qpos[..., left] + qpos[..., right])


def _along_heading(xp, vec: Array, yaw: Array) -> Array:
    """The component of a world vector [..., >= 2] along the heading, over the floor."""
    return vec[..., 0] * xp.cos(yaw) + vec[..., 1] * xp.sin(yaw)


def axle_xy(spec: TaskSpec, s: sensors.Reading, qpos: Array) -> Array:
    """[..., 2] world xy of the axle midpoint: `depth` below the base origin along the base's -z."""
    return qpos[..., 0:2] - _axle_depth(spec, qpos)[..., None] * s.rotation[..., 0:2, 2]


def travel_error(xp, spec: TaskSpec, s: sensors.Reading, qpos, axle_prev, error, command):
    """(axle xy [..., 2], travel error [...] [m]): the position error the odometry would show without slip.

    Privileged, for the reward: the odometry counts a wheel slipping or spun in the air as travel,
    and a policy rewarded on it can ride one wheel and spin the other backwards, odometry at 0
    while it rolls away (docs/experiments.md, "odometry reward"). This is the axle's displacement over the
    floor along the heading, minus the command's, on the same leash as the commanded position
    (references: x - ref = clip(x_prev - ref_prev + dx - v dt, -leash, leash)).
    """
    axle = axle_xy(spec, s, qpos)
    moved = _along_heading(xp, axle - axle_prev, s.yaw)
    leash = spec.cfg.reference_leash[0]
    return axle, xp.clip(error + moved - command[..., 0] * spec.cfg.ctrl_dt, -leash, leash)


def observe(ctx: Step, noise: Array) -> Array:
    """[..., OBS_SIZE] scaled observation of a step; `noise` is a standard normal sample of the same
    shape, scaled by the episode's noise level, and the carry adds the episode's sensor biases."""
    xp, spec, c = ctx.xp, ctx.spec, ctx.carry
    s, qpos, qvel, lay = ctx.reading, ctx.qpos, ctx.qvel, spec.layout
    leg = (qpos[..., lay.leg_qpos] - spec.leg_mid) / spec.leg_half
    cmd = xp.stack(
        [c.command[..., 0], c.command[..., 1], (c.command[..., 2] - spec.leg_mid) / spec.leg_half], axis=-1
    )
    raw = xp.concatenate(
        [
            s.gravity,
            qvel[..., 3:6],
            qvel[..., lay.wheel_qvel],
            leg,
            qvel[..., lay.leg_qvel],
            xp.clip(s.odometry - c.pos_ref, -1.0, 1.0)[..., None],
            sensors.wrap_angle(xp, s.yaw - c.yaw_ref)[..., None],
            cmd,
            c.last_action,
        ],
        axis=-1,
    )
    noisy = raw * spec.obs_scale + noise * c.noise_scale[..., None] * spec.noise_std + c.obs_offset
    return xp.clip(noisy, -OBS_BOUND, OBS_BOUND)


def sensor_offset(xp, spec: TaskSpec, gyro_bias: Array) -> Array:
    """[..., OBS_SIZE] the observation's constant error from a gyro bias [..., 3] rad/s, scaled."""
    sl = obs_slices()["gyro"]
    pad = [
        xp.zeros(gyro_bias.shape[:-1] + (sl.start,)),
        xp.zeros(gyro_bias.shape[:-1] + (OBS_SIZE - sl.stop,)),
    ]
    return xp.concatenate([pad[0], gyro_bias * spec.obs_scale[sl], pad[1]], axis=-1)


def delay_index(xp, latency: Array, substep, substeps: int) -> Array:
    """Which command acts at `substep` of a control period, `latency` physics steps late: 0 the new
    one, k > 0 the one of k periods ago (the delay line's entry k - 1)."""
    return xp.where(substep < latency, (latency - substep + substeps - 1) // substeps, 0)


def action_to_ctrl(xp, spec: TaskSpec, action: Array) -> Array:
    """[..., nu] actuator commands from [..., 4] actions in [-1, 1] (order ACTIONS; ctrl in MJCF order)."""
    # torque = a * limit for the wheels, leg target = mid + a * half for the legs
    return (xp.clip(action, -1.0, 1.0) * spec.action_gain + spec.action_offset)[..., spec.ctrl_order]


def tipped_over(ctx: Step) -> Array:
    """True once the body tips past the config's fall angle (or rolls over): a termination."""
    xp, s = ctx.xp, ctx.reading
    limit = xp.deg2rad(ctx.spec.cfg.fall_deg)
    return (xp.abs(s.pitch) > limit) | (xp.abs(s.roll) > limit)


def closeness(xp, error: Array, width: float) -> Array:
    """exp(-(error / width)^2): 1 on target, falling off over `width`; the tracking terms' shape."""
    return xp.exp(-((error / width) ** 2))


def leg_height(ctx: Step) -> Array:
    """[...] the legs' mean slide-joint position [m]: the body height the height command sets."""
    left, right = ctx.spec.layout.leg_qpos  # two reads: .mean() costs numpy more than the sum
    return 0.5 * (ctx.qpos[..., left] + ctx.qpos[..., right])
