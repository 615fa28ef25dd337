"""What the real robot measures, computed from (qpos, qvel); written against an array namespace.

Every function takes `xp` (numpy or jax.numpy) first, so one definition serves the MJX env, the
Gymnasium env on C MuJoCo and the LQR. The IMU gives attitude (as the gravity direction in the
body frame, plus heading) and body rates; the wheel encoders give wheel angles and speeds
relative to the legs; the leg drives give their positions and speeds.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .robot import Layout

Array = Any


class Reading(NamedTuple):
    """One instant of the robot's sensors, computed once per step and shared by obs, reward, done."""

    rotation: Array  # [..., 3, 3] base orientation, body to world (the IMU's attitude estimate)
    gravity: Array  # [..., 3] unit gravity direction in the base frame (accelerometer at rest)
    pitch: Array  # top forward > 0 [rad], against gravity
    roll: Array  # left side up > 0 [rad], against gravity
    yaw: Array  # heading [rad]
    odometry: Array  # distance rolled by the axle midpoint [m]
    speed: Array  # speed of the axle midpoint [m/s]


def _quat_to_mat() -> np.ndarray:
    """[16, 9]: R (row-major) = outer(q, q) (flattened) @ this, for a unit quaternion q = (w, x, y, z)."""
    w, x, y, z = range(4)
    terms = (  # R[i, j] as sum of coefficient * q_a * q_b
        [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)], [(2, x, y), (-2, w, z)], [(2, x, z), (2, w, y)],
        [(2, x, y), (2, w, z)], [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)], [(2, y, z), (-2, w, x)],
        [(2, x, z), (-2, w, y)], [(2, y, z), (2, w, x)], [(1, w, w), (-1, x, x), (-1, y, y), (1, z, z)],
    )  # fmt: skip
    table = np.zeros((4, 4, 9))
    for k, entry in enumerate(terms):
        for c, a, b in entry:
            table[a, b, k] += c
    return table.reshape(16, 9)


_QUAT_TO_MAT = _quat_to_mat()


def rotation(xp, quat: Array) -> Array:
    """[..., 3, 3] base rotation (body to world) from unit quaternions [..., 4] (w, x, y, z).

    One outer product and one matmul: numpy pays per call, and entry by entry the 9 entries took
    ~40 calls (measured, scripts/bench_gym.py).
    """
    batch = quat.shape[:-1]
    outer = (quat[..., :, None] * quat[..., None, :]).reshape(batch + (16,))
    return (outer @ _QUAT_TO_MAT).reshape(batch + (3, 3))


def _down_in_body(r: Array, down: Array) -> Array:
    """[..., 3] unit gravity direction in the base frame, R^T down; `down` [..., 3] = world gravity direction.

    `down` is (0, 0, -1) on flat ground and tilted on a slope (the envs tilt gravity instead of
    the floor, see envs/terrain.py), so attitude is always measured against true vertical.
    """
    return (down[..., None, :] @ r)[..., 0, :]


def _attitude(xp, g: Array) -> tuple[Array, Array]:
    """Pitch (top forward > 0) and roll (left side up > 0) against gravity, from _down_in_body."""
    return xp.arcsin(xp.clip(g[..., 0], -1.0, 1.0)), xp.arctan2(-g[..., 1], -g[..., 2])


def heading(xp, r: Array) -> Array:
    """Heading [rad] of the body's x axis in the world frame, from rotation."""
    return xp.arctan2(r[..., 1, 0], r[..., 0, 0])


def pitch_roll_yaw(xp, quat: Array, down: Array = (0.0, 0.0, -1.0)) -> tuple[Array, Array, Array]:
    """Pitch and roll against gravity, yaw = heading in the world frame (Z-Y-X on flat ground)."""
    r = rotation(xp, xp.asarray(quat))
    pitch, roll = _attitude(xp, _down_in_body(r, xp.asarray(down, dtype=r.dtype)))
    return pitch, roll, heading(xp, r)


def read(xp, qpos: Array, qvel: Array, layout: Layout, wheel_radius: float, down: Array) -> Reading:
    """Every sensor quantity the task uses, from one pass over the base quaternion."""
    r = rotation(xp, qpos[..., 3:7])
    g = _down_in_body(r, down)
    pitch, roll = _attitude(xp, g)
    return Reading(
        rotation=r,
        gravity=g,
        pitch=pitch,
        roll=roll,
        yaw=heading(xp, r),
        odometry=_rolled(xp, qpos, layout, wheel_radius, r),
        speed=forward_speed(xp, qvel, layout, wheel_radius),
    )


def wrap_angle(xp, angle: Array) -> Array:
    """Angle wrapped to [-pi, pi)."""
    return (angle + xp.pi) % (2 * xp.pi) - xp.pi


def odometry(xp, qpos: Array, layout: Layout, wheel_radius: float) -> Array:
    """Distance rolled by the axle midpoint [m]: wheel encoders plus the pitch against the floor.

    (The floor is the world's z = 0 plane, also where gravity is tilted for a slope.)
    """
    return _rolled(xp, qpos, layout, wheel_radius, rotation(xp, qpos[..., 3:7]))


def _rolled(xp, qpos: Array, layout: Layout, wheel_radius: float, r: Array) -> Array:
    pitch = xp.arcsin(xp.clip(-r[..., 2, 0], -1.0, 1.0))
    left, right = layout.wheel_qpos  # two scalar reads: .mean() costs numpy more than the sum
    return wheel_radius * (0.5 * (qpos[..., left] + qpos[..., right]) + pitch)


def forward_speed(xp, qvel: Array, layout: Layout, wheel_radius: float) -> Array:
    """Speed of the axle midpoint [m/s] from wheel speeds and the gyro's pitch rate."""
    left, right = layout.wheel_qvel
    return wheel_radius * (0.5 * (qvel[..., left] + qvel[..., right]) + qvel[..., 4])
