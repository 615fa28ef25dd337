"""Terrain: slopes as tilted gravity, bumps as capsules across the floor, drawn per episode.

A uniform slope of angle a is the flat floor under gravity tilted by a: the physics is exact for
an incline of any size, costs nothing (one model field per env) and needs no geometry MJX might not
collide. Driving along the tilt is a ramp (up or down), across it a side slope. Bumps are `bumps`
parallel capsules lying on the floor (MJX collides spheres with capsules), half-buried so
`h` of each shows: a washboard whose heading, phase and height are drawn per episode, so a robot
driving any way meets them at some angle. Only the wheels collide with them (explicit pairs).
"""

from __future__ import annotations

import functools
from typing import Any

import mujoco
import numpy as np

from .arrays import written
from .config import EnvConfig
from .robot import MJCF_PATH, WHEEL_JOINTS, load_model

Array = Any
UNIFORMS = 5  # slope angle, slope direction, bump heading, bump phase, bump height
BUMP_LENGTH = 6.0  # m: longer than any episode's path across them
HIDDEN_Z = -1.0  # a bump of (near) zero height sits here, clear of the wheels


def model_for(cfg: EnvConfig) -> mujoco.MjModel:
    """The compiled model an env config asks for: its terrain and solver caps (cached; copy to edit)."""
    return model(cfg.bumps, cfg.bump_height, cfg.solver_iterations, cfg.solver_ls_iterations)


@functools.cache
def model(bumps: int, bump_radius: float, iterations: int, ls_iterations: int) -> mujoco.MjModel:
    """The robot's MJCF plus `bumps` capsules of radius `bump_radius`, with these solver caps."""
    m = _with_bumps(bumps, bump_radius)
    m.opt.iterations, m.opt.ls_iterations = iterations, ls_iterations
    # The base's inertial frame is its body frame in the MJCF, so the compiler marks it "same
    # frame" and C MuJoCo would ignore a COM written per episode (body_ipos; MJX always applies
    # it). Cleared, both sims move the COM; at the MJCF's ipos of zero nothing else changes.
    m.body_sameframe[m.body("base").id] = 0
    return m


def _with_bumps(bumps: int, bump_radius: float) -> mujoco.MjModel:
    if bumps == 0:
        return load_model()
    spec = mujoco.MjSpec.from_file(str(MJCF_PATH))
    for i in range(bumps):
        spec.worldbody.add_geom(
            name=f"bump{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[bump_radius, BUMP_LENGTH / 2, 0],
            pos=[0, 0, HIDDEN_Z],
            # Not the world frame's orientation: C MuJoCo would then mark the geom "same frame as
            # its body" and ignore the per-episode geom_quat (MJX does not), so the sims would differ.
            quat=[np.sqrt(0.5), -np.sqrt(0.5), 0, 0],
            rgba=[0.55, 0.45, 0.3, 1],
            contype=0,
            conaffinity=0,
        )
        for wheel in WHEEL_JOINTS:  # the wheel geoms share their joints' names
            spec.add_pair(name=f"{wheel}_bump{i}", geomname1=wheel, geomname2=f"bump{i}", condim=3)
    return spec.compile()


def bump_geoms(m: mujoco.MjModel) -> np.ndarray:
    """Geom ids of the bumps in `m` (empty on flat ground)."""
    ids = [m.geom(i).id for i in range(m.ngeom) if m.geom(i).name.startswith("bump")]
    return np.array(ids, dtype=int)


def down(xp, cfg: EnvConfig, u: Array) -> Array:
    """[..., 3] unit gravity direction: tilted by U(0, slope_deg) towards a uniform random heading."""
    tilt = xp.deg2rad(cfg.slope_deg) * u[..., 0]
    heading = 2 * xp.pi * u[..., 1]
    return xp.stack([xp.sin(tilt) * xp.cos(heading), xp.sin(tilt) * xp.sin(heading), -xp.cos(tilt)], axis=-1)


def bump_fields(xp, m: mujoco.MjModel, nominal: dict[str, Array], cfg: EnvConfig, u: Array) -> dict:
    """geom_pos and geom_quat [..., ngeom, k] with the bumps laid out (u [..., UNIFORMS]: this module's)."""
    ids = bump_geoms(m)
    n = len(ids)
    heading = 2 * xp.pi * u[..., 2]  # the direction the bumps follow each other in
    along = xp.stack([xp.cos(heading), xp.sin(heading)], axis=-1)
    offsets = (np.arange(n) - (n - 1) / 2 + u[..., 3, None] - 0.5) * cfg.bump_spacing  # start among them
    height = cfg.bump_height * u[..., 4]
    z = xp.where(height > 1e-3, height - cfg.bump_height, HIDDEN_Z)
    batch = heading.shape
    z = xp.broadcast_to(z[..., None, None], batch + (n, 1))
    pos = xp.concatenate([offsets[..., None] * along[..., None, :], z], axis=-1)
    # capsule axis (local z) laid flat, across `along`: yaw(heading) * rotx(-90 deg)
    c, w, s = np.sqrt(0.5), xp.cos(heading / 2), xp.sin(heading / 2)
    quat = xp.broadcast_to((c * xp.stack([w, -w, -s, s], axis=-1))[..., None, :], batch + (n, 4))
    return {
        name: written(
            xp.broadcast_to(nominal[name], batch + nominal[name].shape), [((ids, slice(None)), value)]
        )
        for name, value in (("geom_pos", pos), ("geom_quat", quat))
    }


def upright_pitch(xp, down_world: Array, yaw: Array) -> Array:
    """Pitch about the heading's axle that puts the body upright against `down_world` (0 on flat)."""
    up_forward = -(down_world[..., 0] * xp.cos(yaw) + down_world[..., 1] * xp.sin(yaw))
    return xp.arctan2(up_forward, -down_world[..., 2])
