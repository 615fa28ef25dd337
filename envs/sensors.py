"""What the real robot measures, computed from (qpos, qvel); written against an array namespace.

Every function takes `xp` (numpy or jax.numpy) first, so one definition serves the MJX env, the
Gymnasium env on C MuJoCo and the LQR. The IMU gives attitude (as the gravity direction in the
body frame, plus heading) and body rates; the wheel encoders give wheel angles and speeds
relative to the legs; the leg drives give their positions and speeds.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from envs.robot import Layout

Array = Any


class Reading(NamedTuple):
    """One instant of the robot's sensors, computed once per step and shared by obs, reward, done."""

    gravity: Array  # [..., 3] unit gravity direction in the base frame (accelerometer at rest)
    pitch: Array  # top forward > 0 [rad], against gravity
    roll: Array  # left side up > 0 [rad], against gravity
    yaw: Array  # heading [rad]
    odometry: Array  # distance rolled by the axle midpoint [m]
    speed: Array  # speed of the axle midpoint [m/s]


def _rotation_entries(xp, quat: Array) -> tuple[Array, ...]:
    """R[i, j] of the base rotation (body to world) for a unit quaternion (w, x, y, z), row-major.

    Entry by entry, no stacking: building the matrix with stack cost the numpy env more than its
    physics (measured, scripts/bench_gym.py).
    """
    w, x, y, z = (quat[..., i] for i in range(4))
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def _down_in_body(r: tuple[Array, ...], down: Array) -> tuple[Array, Array, Array]:
    """Unit gravity direction in the base frame, R^T down; `down` = world gravity direction.

    `down` is (0, 0, -1) on flat ground and tilted on a slope (the envs tilt gravity instead of
    the floor, see envs/terrain.py), so attitude is always measured against true vertical.
    """
    return tuple(r[j] * down[0] + r[3 + j] * down[1] + r[6 + j] * down[2] for j in range(3))


def _attitude(xp, g: tuple[Array, Array, Array]) -> tuple[Array, Array]:
    """Pitch (top forward > 0) and roll (left side up > 0) against gravity, from _down_in_body."""
    return xp.arcsin(xp.clip(g[0], -1.0, 1.0)), xp.arctan2(-g[1], -g[2])


def pitch_roll_yaw(xp, quat: Array, down: Array = (0.0, 0.0, -1.0)) -> tuple[Array, Array, Array]:
    """Pitch and roll against gravity, yaw = heading in the world frame (Z-Y-X on flat ground)."""
    r = _rotation_entries(xp, quat)
    pitch, roll = _attitude(xp, _down_in_body(r, down))
    return pitch, roll, xp.arctan2(r[3], r[0])


def read(xp, qpos: Array, qvel: Array, layout: Layout, wheel_radius: float, down: Array) -> Reading:
    """Every sensor quantity the task uses, from one pass over the base quaternion."""
    r = _rotation_entries(xp, qpos[..., 3:7])
    g = _down_in_body(r, down)
    pitch, roll = _attitude(xp, g)
    return Reading(
        gravity=xp.stack(g, axis=-1),
        pitch=pitch,
        roll=roll,
        yaw=xp.arctan2(r[3], r[0]),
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
    return _rolled(xp, qpos, layout, wheel_radius, _rotation_entries(xp, qpos[..., 3:7]))


def _rolled(xp, qpos: Array, layout: Layout, wheel_radius: float, r: tuple[Array, ...]) -> Array:
    pitch = xp.arcsin(xp.clip(-r[6], -1.0, 1.0))
    left, right = layout.wheel_qpos  # two scalar reads: .mean() costs numpy more than the sum
    return wheel_radius * (0.5 * (qpos[..., left] + qpos[..., right]) + pitch)


def forward_speed(xp, qvel: Array, layout: Layout, wheel_radius: float) -> Array:
    """Speed of the axle midpoint [m/s] from wheel speeds and the gyro's pitch rate."""
    left, right = layout.wheel_qvel
    return wheel_radius * (0.5 * (qvel[..., left] + qvel[..., right]) + qvel[..., 4])
