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
    pitch: Array  # top forward > 0 [rad]
    roll: Array  # about forward [rad]
    yaw: Array  # heading [rad]
    odometry: Array  # distance rolled by the axle midpoint [m]
    speed: Array  # speed of the axle midpoint [m/s]


def _tilt_rows(xp, quat: Array) -> tuple[Array, ...]:
    """R[2, 0], R[2, 1], R[2, 2], R[1, 0], R[0, 0] of the base rotation (body to world), (w, x, y, z).

    Only the entries attitude and heading need, element by element: stacking the whole matrix
    cost the numpy env more than its physics (measured, scripts/bench_gym.py).
    """
    w, x, y, z = (quat[..., i] for i in range(4))
    return (
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
        2 * (x * y + w * z),
        1 - 2 * (y * y + z * z),
    )


def pitch_roll_yaw(xp, quat: Array) -> tuple[Array, Array, Array]:
    """Z-Y-X Euler angles: pitch (top forward > 0), roll (about forward), yaw (heading)."""
    r20, r21, r22, r10, r00 = _tilt_rows(xp, quat)
    return xp.arcsin(xp.clip(-r20, -1.0, 1.0)), xp.arctan2(r21, r22), xp.arctan2(r10, r00)


def read(xp, qpos: Array, qvel: Array, layout: Layout, wheel_radius: float) -> Reading:
    """Every sensor quantity the task uses, from one pass over the base quaternion."""
    r20, r21, r22, r10, r00 = _tilt_rows(xp, qpos[..., 3:7])
    pitch = xp.arcsin(xp.clip(-r20, -1.0, 1.0))
    return Reading(
        gravity=-xp.stack([r20, r21, r22], axis=-1),
        pitch=pitch,
        roll=xp.arctan2(r21, r22),
        yaw=xp.arctan2(r10, r00),
        odometry=odometry(xp, qpos, layout, wheel_radius, pitch),
        speed=forward_speed(xp, qvel, layout, wheel_radius),
    )


def wrap_angle(xp, angle: Array) -> Array:
    """Angle wrapped to [-pi, pi)."""
    return (angle + xp.pi) % (2 * xp.pi) - xp.pi


def odometry(xp, qpos: Array, layout: Layout, wheel_radius: float, pitch: Array | None = None) -> Array:
    """Distance rolled by the axle midpoint [m] (wheel encoders + pitch, as the robot knows it)."""
    if pitch is None:
        pitch = pitch_roll_yaw(xp, qpos[..., 3:7])[0]
    left, right = layout.wheel_qpos  # two scalar reads: .mean() costs numpy more than the sum
    wheel = 0.5 * (qpos[..., left] + qpos[..., right])
    return wheel_radius * (wheel + pitch)


def forward_speed(xp, qvel: Array, layout: Layout, wheel_radius: float) -> Array:
    """Speed of the axle midpoint [m/s] from wheel speeds and the gyro's pitch rate."""
    left, right = layout.wheel_qvel
    return wheel_radius * (0.5 * (qvel[..., left] + qvel[..., right]) + qvel[..., 4])
