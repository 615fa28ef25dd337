"""Per-episode model draws from uniform samples: the robot's parameters and the terrain.

Batch-generic like envs/task.py: u [..., UNIFORMS] gives fields [..., *field shape].

u[:ROBOT_UNIFORMS] randomize the robot (mass, COM, friction, motors, legs, sensors; off with
cfg['randomize'] = False); u[ROBOT_UNIFORMS:] lay out the terrain (envs/terrain.py), which is part
of the task and applies either way. `uniforms` is the inverse: the draw that gives chosen values
(the eval scenarios name their plants in physical units).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from . import terrain
from .config import EnvConfig
from .robot import Layout

Array = Any
ROBOT_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "pair_friction",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
)
TERRAIN_FIELDS = ("geom_pos", "geom_quat")  # the bumps; only where the model has some
# The robot's draws in order; each maps one uniform to a value in its config range.
ROBOT_DRAWS = (
    "mass", "com_x", "com_y", "friction", "motor_strength", "leg_stiffness", "leg_force",
    "noise_scale", "gyro_bias_x", "gyro_bias_y", "gyro_bias_z",
)  # fmt: skip
ROBOT_UNIFORMS = len(ROBOT_DRAWS)
UNIFORMS = ROBOT_UNIFORMS + terrain.UNIFORMS
NOMINAL = {"mass": 1.0, "com_x": 0.0, "com_y": 0.0, "friction": 1.0, "noise_scale": 1.0}  # others: 1 or 0
_GYRO = ("gyro_bias_x", "gyro_bias_y", "gyro_bias_z")
# The config key each draw's range comes from: a pair (lo, hi), or a spread s, U(-s, s) about the
# nominal value (mass: a scale U(1 - s, 1 + s); COM [m]; gyro bias [rad/s]).
RANGE_KEY = {
    "mass": "mass_scale", "com_x": "com_shift", "com_y": "com_shift", "friction": "friction",
    "motor_strength": "motor_strength", "leg_stiffness": "leg_stiffness", "leg_force": "leg_force",
    "noise_scale": "obs_noise_scale", **dict.fromkeys(_GYRO, "gyro_bias"),
}  # fmt: skip


def nominal_value(draw: str) -> float:
    """The MJCF robot's value of a draw (a scale of 1, no shift, no bias, friction 1)."""
    return NOMINAL.get(draw, 0.0 if draw in _GYRO else 1.0)


def value_range(cfg: EnvConfig, draw: str) -> tuple[float, float]:
    """(lo, hi) the uniform of `draw` spans under `cfg` (RANGE_KEY)."""
    value = getattr(cfg, RANGE_KEY[draw])
    if isinstance(value, tuple):
        return value
    return nominal_value(draw) - value, nominal_value(draw) + value


def drawn(cfg: EnvConfig, draw: str, u: Array) -> Array:
    """[...] the value of `draw` for episodes of uniforms u [..., UNIFORMS]."""
    lo, hi = value_range(cfg, draw)
    return lo + (hi - lo) * u[..., ROBOT_DRAWS.index(draw)]


def uniforms(cfg: EnvConfig, values: dict[str, float], terrain_u=(0.0, 0.0, 0.0, 0.5, 0.0)) -> np.ndarray:
    """[UNIFORMS] the draw that gives the robot `values` (draw -> value), the rest nominal, under `cfg`.

    A value outside its range, or a nominal one outside it, is an error: the draw cannot give it.
    The terrain's uniforms default to flat ground without bumps.
    """
    u = np.empty(UNIFORMS)
    for i, draw in enumerate(ROBOT_DRAWS):
        lo, hi = value_range(cfg, draw)
        value = values.get(draw, nominal_value(draw))
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise ValueError(f"{draw} = {value:g} lies outside the config's range [{lo:g}, {hi:g}]")
        u[i] = 0.5 if hi == lo else (value - lo) / (hi - lo)
    u[ROBOT_UNIFORMS:] = terrain_u
    return u


def nominal(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """The randomized fields' nominal values (copies)."""
    fields = ROBOT_FIELDS + (TERRAIN_FIELDS if len(terrain.bump_geoms(model)) else ())
    return {f: np.array(getattr(model, f)) for f in fields}


def down(xp, cfg: EnvConfig, u: Array) -> Array:
    """[..., 3] the episode's unit gravity direction (tilted on a slope)."""
    return terrain.down(xp, cfg, u[..., ROBOT_UNIFORMS:])


def _scale_rows(xp, arr, rows, cols, factor):
    """arr [..., R, C] with arr[..., rows, cols] scaled by factor [...]."""
    mask = np.zeros(arr.shape[-2:], dtype=bool)
    mask[np.ix_(rows, cols)] = True
    return xp.where(mask, arr * factor[..., None, None], arr)


def randomized(xp, model: mujoco.MjModel, fields: dict[str, Array], cfg: EnvConfig, u: Array) -> dict:
    """Model fields for episodes from u [..., UNIFORMS] (each [..., *shape]; robot nominal if not randomized).

    Fields that no draw changes come back as they are in `fields`, without the batch dims.
    """
    out = dict(fields)
    if "geom_pos" in fields:
        out.update(terrain.bump_fields(xp, model, fields, cfg, u[..., ROBOT_UNIFORMS:]))
    if cfg.randomize:
        out.update(_robot(xp, model, fields, cfg, u))
    return out


def sensor_errors(xp, cfg: EnvConfig, u: Array) -> tuple[Array, Array]:
    """(noise scale [...], gyro bias [..., 3] rad/s) of episodes; nominal (1, 0) if not randomized."""
    if not cfg.randomize:
        return xp.ones(u.shape[:-1]), xp.zeros(u.shape[:-1] + (3,))
    return drawn(cfg, "noise_scale", u), xp.stack([drawn(cfg, g, u) for g in _GYRO], axis=-1)


def _robot(xp, model: mujoco.MjModel, fields: dict[str, Array], cfg: EnvConfig, u: Array) -> dict:
    lay = Layout.of(model)
    base = np.array([lay.base_body])
    mass, friction = drawn(cfg, "mass", u), drawn(cfg, "friction", u)
    shift = xp.stack([drawn(cfg, "com_x", u), drawn(cfg, "com_y", u)], axis=-1)
    strength, force = drawn(cfg, "motor_strength", u), drawn(cfg, "leg_force", u)
    stiff = drawn(cfg, "leg_stiffness", u)
    wheel_pairs = np.array([model.pair(f"{w}_floor").id for w in ("wheel_L", "wheel_R")])
    ipos_shift = np.zeros(fields["body_ipos"].shape)
    ipos_shift[lay.base_body, :2] = 1.0
    friction_mask = np.zeros(fields["pair_friction"].shape, dtype=bool)
    friction_mask[wheel_pairs, :2] = True  # both tangential directions
    com = xp.concatenate([shift, xp.zeros(shift.shape[:-1] + (1,))], axis=-1)
    return {
        "body_mass": _scale_rows(xp, fields["body_mass"][:, None], base, [0], mass)[..., 0],
        "body_inertia": _scale_rows(xp, fields["body_inertia"], base, [0, 1, 2], mass),
        "body_ipos": fields["body_ipos"] + ipos_shift * com[..., None, :],
        "pair_friction": xp.where(friction_mask, friction[..., None, None], fields["pair_friction"]),
        "actuator_gainprm": _scale_rows(
            xp,
            _scale_rows(xp, fields["actuator_gainprm"], lay.wheel_act, [0], strength),
            lay.leg_act,
            [0],
            stiff,
        ),
        "actuator_biasprm": _scale_rows(xp, fields["actuator_biasprm"], lay.leg_act, [1, 2], stiff),
        "actuator_forcerange": _scale_rows(xp, fields["actuator_forcerange"], lay.leg_act, [0, 1], force),
    }
