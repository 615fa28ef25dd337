"""What the real robot measures, computed from (qpos, qvel); written against an array namespace.

Every function takes `xp` (numpy or jax.numpy) first, so one definition serves the MJX env, the
Gymnasium env on C MuJoCo and the LQR. The IMU gives attitude (as the gravity direction in the
body frame, plus heading) and body rates; the wheel encoders give wheel angles and speeds
relative to the legs; the leg drives give their positions and speeds.
"""

from __future__ import annotations

from typing import Any

from envs.robot import Layout

Array = Any


def rotation_matrix(xp, quat: Array) -> Array:
    """[..., 3, 3] rotation matrix (body to world) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (quat[..., i] for i in range(4))
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def gravity_in_body(xp, quat: Array) -> Array:
    """[..., 3] unit gravity direction in the base frame (what an IMU's accelerometer sees at rest)."""
    rot = rotation_matrix(xp, quat)
    return -rot[..., 2, :]


def pitch_roll_yaw(xp, quat: Array) -> tuple[Array, Array, Array]:
    """Z-Y-X Euler angles: pitch (top forward > 0), roll (about forward), yaw (heading)."""
    rot = rotation_matrix(xp, quat)
    pitch = xp.arcsin(xp.clip(-rot[..., 2, 0], -1.0, 1.0))
    roll = xp.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    yaw = xp.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return pitch, roll, yaw


def wrap_angle(xp, angle: Array) -> Array:
    """Angle wrapped to [-pi, pi)."""
    return (angle + xp.pi) % (2 * xp.pi) - xp.pi


def odometry(xp, qpos: Array, layout: Layout, wheel_radius: float) -> Array:
    """Distance rolled by the axle midpoint [m] (wheel encoders + pitch, as the robot knows it)."""
    pitch, _, _ = pitch_roll_yaw(xp, qpos[..., 3:7])
    wheel = qpos[..., layout.wheel_qpos].mean(axis=-1)
    return wheel_radius * (wheel + pitch)


def forward_speed(xp, qvel: Array, layout: Layout, wheel_radius: float) -> Array:
    """Speed of the axle midpoint [m/s] from wheel speeds and the gyro's pitch rate."""
    return wheel_radius * (qvel[..., layout.wheel_qvel].mean(axis=-1) + qvel[..., 4])
