"""Per-episode model draws from uniform samples: the robot's parameters and the terrain.

Batch-generic like envs/task.py: u [..., UNIFORMS] gives fields [..., *field shape].

u[:ROBOT_UNIFORMS] randomize the robot (mass, COM, friction, motors, legs; off with
cfg['randomize'] = False); u[ROBOT_UNIFORMS:] lay out the terrain (envs/terrain.py), which is part
of the task and applies either way.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from twowheel.envs import terrain
from twowheel.envs.config import EnvConfig
from twowheel.envs.robot import Layout

Array = Any
ROBOT_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "pair_friction",
    "actuator_gainprm",
    "actuator_biasprm",
)
TERRAIN_FIELDS = ("geom_pos", "geom_quat")  # the bumps; only where the model has some
ROBOT_UNIFORMS = 6  # mass, com x, com y, friction, motor strength, leg stiffness
UNIFORMS = ROBOT_UNIFORMS + terrain.UNIFORMS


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


def _robot(xp, model: mujoco.MjModel, fields: dict[str, Array], cfg: EnvConfig, u: Array) -> dict:
    lay = Layout.of(model)
    base = np.array([lay.base_body])
    mass = 1 + cfg.mass_scale * (2 * u[..., 0] - 1)
    shift = cfg.com_shift * (2 * u[..., 1:3] - 1)
    friction = cfg.friction[0] + (cfg.friction[1] - cfg.friction[0]) * u[..., 3]
    strength = cfg.motor_strength[0] + (cfg.motor_strength[1] - cfg.motor_strength[0]) * u[..., 4]
    stiff = cfg.leg_stiffness[0] + (cfg.leg_stiffness[1] - cfg.leg_stiffness[0]) * u[..., 5]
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
    }
