"""The env config: one frozen, typed object per env, resolved once (envs.resolve_config) and shared.

The MJX env, the C MuJoCo batch and its Gymnasium view, the eval rollouts and the training config all
take an `EnvConfig`; it names its task, so it is all an env needs. The defaults here are shared by
every task; a task's file (envs/tasks/) changes only what makes it that task and gives its reward
scales, which have no shared default: each names the terms of its task's `terms`. `config_problem` is
the range and consistency check of a config against the robot's own bounds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from .robot import CONTROL_DT

# The two groups are tables keyed by name (observation fields of envs.task.OBS_FIELDS, reward
# terms of the task's `terms`) that the task code looks up and iterates by name, so they stay
# mappings: typed fields would repeat those name lists. EnvConfig copies them into fresh dicts.
OBS_NOISE = {  # standard deviation per observation field, in its physical units
    "gravity": 0.02,
    "gyro": 0.05,
    "wheel_speed": 0.2,
    "leg_pos": 0.01,
    "leg_vel": 0.02,
    "pos_error": 0.01,
    "heading_error": 0.01,
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class EnvConfig:
    """A task's env config, fully resolved; `to_dict()` is its YAML/JSON form (without the task).

    Frozen: fields cannot be rebound (dataclasses.replace makes a changed copy). Pairs are tuples
    and the groups fresh dicts whatever the input (lists from YAML, JSON), so equal values compare
    equal; nothing writes into the groups.
    """

    task: str  # the task these values belong to (envs.tasks.names())
    ctrl_dt: float = CONTROL_DT  # control period [s]; physics substeps = ctrl_dt / MJCF timestep
    # Newton solver caps, set on the compiled model (both sims; the MJCF says 4 and 8). MJX runs
    # them out in float32 where C MuJoCo stops early: 3 and 4 gave the same MJX-vs-C agreement
    # as 4 and 8 (scripts/bench_solver.py) at ~1.6x the MJX env steps/s on the CPU; 2 iterations
    # put MJX 6-750x further from C MuJoCo (BENCHMARKS.md, solver rows).
    solver_iterations: int = 3
    solver_ls_iterations: int = 4
    episode_s: float = 10.0  # episode length of the Gymnasium env [s] (Brax: train.episode_length)
    # Start: tilted about the axle, rolling and turning, legs anywhere in leg_range.
    init_pitch_deg: float = 15.0
    init_pitch_rate: float = 1.0
    init_speed: float = 0.3
    init_yaw_rate: float = 0.5
    leg_range: tuple[float, float] = (0.02, 0.14)
    fall_deg: float = 50.0
    # Commands: forward speed [m/s], yaw rate [rad/s], height = leg target [m] in leg_range.
    command_speed: float = 0.0
    command_yaw_rate: float = 0.0
    command_still_prob: float = 1.0
    command_resample_s: float = 0.0  # 0: one command per episode
    # Anti-windup: the commanded position [m] and heading [rad] stay this close to the robot's
    # (task.references). Without it a drive policy lagging a speed step stores the lag and pays it
    # back by overshooting (docs/experiments.md, "reference leash"). A heading leash of pi or
    # more leaves the heading unleashed; [1e9, pi] turns the leash off (config values are finite).
    reference_leash: tuple[float, float] = (0.25, math.pi)
    # Widths of the exp(-(error / width)^2) tracking rewards: speed [m/s], yaw rate [rad/s].
    tracking_width: tuple[float, float] = (0.25, 0.25)
    position_width: float = 0.1  # of the position term exp(-(true travel error / width)^2) [m]
    # Robustness: pushes (velocity kicks to the base), latency, sensor noise, randomization.
    push_interval_s: float = 3.0  # mean time between pushes; 0 disables
    push_speed: float = 0.4  # largest kick [m/s] (impulse = body mass * kick)
    # Actuation latency: an action is applied 0..N physics steps late, U{0..N} per episode. Past one
    # control period the commands wait in a delay line (up to MAX_LATENCY_PERIODS periods).
    latency_substeps_max: int = 1
    obs_noise: Mapping[str, float] = dataclasses.field(default_factory=lambda: OBS_NOISE)
    randomize: bool = True
    mass_scale: float = 0.15  # body mass and inertia x U(1 - s, 1 + s)
    com_shift: float = 0.02  # body COM shift along x and y, U(-s, s) [m]
    friction: tuple[float, float] = (0.7, 1.2)  # wheel-floor sliding friction (the eval suite goes to 0.3)
    motor_strength: tuple[float, float] = (0.85, 1.1)  # wheel torque per command
    leg_stiffness: tuple[float, float] = (0.8, 1.2)  # leg servo kp and kv scale
    leg_force: tuple[float, float] = (1.0, 1.0)  # leg drives' force limit scale
    # Sensors, drawn per episode with the robot: every obs_noise level x U(lo, hi), and a constant
    # bias U(-s, s) [rad/s] on each gyro axis (a real IMU's turn-on bias).
    obs_noise_scale: tuple[float, float] = (1.0, 1.0)
    gyro_bias: float = 0.0
    # Terrain (envs/terrain.py): slopes as tilted gravity, a washboard of capsule bumps.
    slope_deg: float = 0.0  # ground slope U(0, s) towards a random heading [deg]; 0: flat
    bumps: int = 0  # capsules across the floor; 0: none
    bump_height: float = 0.03  # the most of a bump that shows, U(0, h) per episode [m]
    bump_spacing: float = 1.5  # between neighbouring bumps [m]
    reward_scales: Mapping[str, float]  # reward term -> its weight, the task's terms each (envs/tasks/)

    def __post_init__(self) -> None:
        """Pairs as tuples, groups as fresh dicts, whatever the input (YAML and JSON give lists)."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list | tuple):
                object.__setattr__(self, f.name, tuple(value))
            elif isinstance(value, Mapping):
                object.__setattr__(self, f.name, dict(value))

    def to_dict(self) -> dict[str, Any]:
        """The values as plain YAML/JSON data (lists for pairs), without the task.

        `envs.resolve_config(cfg.task, cfg.to_dict()) == cfg`.
        """
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self) if f.name != "task"}


def _plain(value: Any) -> Any:
    """A field's value as YAML/JSON data: tuples as lists, groups as fresh dicts."""
    if isinstance(value, tuple):
        return list(value)
    return dict(value) if isinstance(value, Mapping) else value


MAX_CTRL_DT = 0.1  # s: the longest control period of a config
MAX_EPISODE_S = 3600.0  # s
MAX_PUSH_SPEED = 5.0  # m/s, the largest push kick
MAX_LATENCY_PERIODS = 4  # control periods the delay line holds
MAX_GYRO_BIAS = 1.0  # rad/s: a gyro that far off is broken, not biased


def config_problem(
    cfg: EnvConfig, timestep: float, leg_limits: tuple[float, float]
) -> tuple[str, str] | None:
    """The first value of an env config the envs cannot run, as (dotted key, what is wrong), or None.

    Types are the config loader's business; this is about ranges and consistency, with the MJCF's
    physics step and leg joint limits as the robot's own bounds.
    """
    dt = cfg.ctrl_dt
    if not dt >= timestep - 1e-12:
        return "ctrl_dt", f"{dt} s is shorter than the physics step {timestep} s (MJCF timestep)"
    if not dt <= MAX_CTRL_DT:
        return "ctrl_dt", f"{dt} s is longer than {MAX_CTRL_DT} s (balancing needs 10 Hz control or faster)"
    if abs(dt / timestep - round(dt / timestep)) > 1e-6:
        return "ctrl_dt", f"{dt} s is not a whole number of physics steps of {timestep} s"
    positive = ("episode_s", "fall_deg", "solver_iterations", "solver_ls_iterations", "position_width")
    nonneg = (
        "init_pitch_deg", "init_pitch_rate", "init_speed", "init_yaw_rate", "command_speed",
        "command_yaw_rate", "command_resample_s", "push_interval_s", "push_speed", "com_shift",
        "latency_substeps_max", "gyro_bias",
    )  # fmt: skip
    for key, value in ((k, getattr(cfg, k)) for k in positive):
        if not value > 0:
            return key, f"must be > 0, got {value}"
    for key, value in ((k, getattr(cfg, k)) for k in nonneg):
        if not value >= 0:
            return key, f"must be >= 0, got {value}"
    if not cfg.episode_s <= MAX_EPISODE_S:
        return "episode_s", f"must be at most {MAX_EPISODE_S:g} s (an hour), got {cfg.episode_s}"
    if not cfg.push_speed <= MAX_PUSH_SPEED:
        return "push_speed", f"must be at most {MAX_PUSH_SPEED:g} m/s, got {cfg.push_speed}"
    if len(cfg.reference_leash) != 2 or not min(cfg.reference_leash) > 0:
        leash = list(cfg.reference_leash)
        return "reference_leash", f"must be [position m, heading rad], both > 0, got {leash}"
    if not min(cfg.tracking_width) > 0:
        return "tracking_width", f"must be > 0, got {list(cfg.tracking_width)}"
    if cfg.fall_deg > 90 or cfg.init_pitch_deg >= cfg.fall_deg:
        return "init_pitch_deg", f"{cfg.init_pitch_deg} must be below fall_deg {cfg.fall_deg} (<= 90)"
    most = MAX_LATENCY_PERIODS * round(dt / timestep)
    if cfg.latency_substeps_max > most:
        why = f"more than {MAX_LATENCY_PERIODS} control periods ({most} physics steps)"
        return "latency_substeps_max", f"{cfg.latency_substeps_max} is {why}"
    if not cfg.gyro_bias <= MAX_GYRO_BIAS:
        return "gyro_bias", f"must be at most {MAX_GYRO_BIAS:g} rad/s, got {cfg.gyro_bias}"
    if not 0 <= cfg.command_still_prob <= 1:
        return "command_still_prob", f"must be a probability in [0, 1], got {cfg.command_still_prob}"
    if not 0 <= cfg.slope_deg <= 25:
        return "slope_deg", f"must be in [0, 25] (the legs level up to ~22 deg), got {cfg.slope_deg}"
    if not 0 <= cfg.bumps <= 16:
        return "bumps", f"must be in [0, 16] (each adds two contact pairs), got {cfg.bumps}"
    if not 0 < cfg.bump_height <= 0.06 or not cfg.bump_spacing > 0:
        return "bump_height", "must be in (0, 0.06] m (the wheel radius is 0.08 m), bump_spacing > 0"
    if not 0 <= cfg.mass_scale < 1:
        return "mass_scale", f"must be in [0, 1) (mass x U(1 - s, 1 + s)), got {cfg.mass_scale}"
    lo, hi = cfg.leg_range if len(cfg.leg_range) == 2 else (None, None)
    if lo is None or not leg_limits[0] <= lo < hi <= leg_limits[1]:
        return "leg_range", f"must be [lo, hi] with {leg_limits[0]} <= lo < hi <= {leg_limits[1]} (leg joint)"
    for key in ("friction", "motor_strength", "leg_stiffness", "leg_force", "obs_noise_scale"):
        pair = getattr(cfg, key)
        if len(pair) != 2 or not 0 < pair[0] <= pair[1]:
            why = "a negative scale flips the sign"
            return key, f"must be [lo, hi] with 0 < lo <= hi ({why}), got {list(pair)}"
    for group in ("obs_noise", "reward_scales"):
        for key, value in getattr(cfg, group).items():
            if value < 0:
                why = "a noise level" if group == "obs_noise" else "terms carry their own sign; a scale"
                return f"{group}.{key}", f"{why} must be >= 0, got {value}"
    return None
