"""MuJoCo's own linearization (`mjd_transitionFD`) in the full model's coordinates (legs and roll).

As tests/mujoco_linearization.py does for the planar model: a reduced state
z = (x, pitch, yaw, height, roll, v, pitch_rate, yaw_rate, height_rate, roll_rate) is embedded in
MuJoCo's tangent space as the motion that keeps both wheels on the ground and rolling (E), MuJoCo
takes one step (A_full), and the result is read back (P). The kinematics here are written apart
from envs/full_dynamics.py (numpy, rotation matrices), so the test checks the derivation's too.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twowheel.envs.robot import Layout, legged_params, upright_qpos


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _frames(yaw: float, pitch: float, roll: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heading, pitched and body rotation matrices (ZYX, MuJoCo's free joint)."""
    heading = _rot(2, yaw)
    pitched = heading @ _rot(1, pitch)
    return heading, pitched, pitched @ _rot(0, roll)


def _euler(quat: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of a unit quaternion, ZYX."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    r = mat.reshape(3, 3)
    return (
        float(np.arctan2(r[1, 0], r[0, 0])),
        float(-np.arcsin(r[2, 0])),
        float(np.arctan2(r[2, 1], r[2, 2])),
    )


class Embedding:
    """Maps between the reduced state z and MuJoCo's (qpos, qvel) about a settled standing state."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.layout, self.p = model, Layout.of(model), legged_params(model)
        self.qpos0 = data.qpos.copy()
        # The contacts' settled penetration, kept as an offset of the kinematic base height.
        z = self.reduced(data.qpos, data.qvel)
        self.sink = 0.0
        self.sink = data.qpos[2] - self.full(z)[0][2]

    def _wheel_terms(self, z: np.ndarray):
        p = self.p
        _, pitch, yaw, height, roll, v, pitch_rate, yaw_rate, height_rate, roll_rate = z
        heading, pitched, body = _frames(yaw, pitch, roll)
        omega = yaw_rate * np.array([0, 0, 1.0]) + pitch_rate * heading[:, 1] + roll_rate * pitched[:, 0]
        half = p.track_width / 2 * np.tan(roll)
        half_rate = p.track_width / 2 * roll_rate / np.cos(roll) ** 2
        legs = np.array([height + half, height - half])
        leg_rates = np.array([height_rate + half_rate, height_rate - half_rate])
        y = np.array([p.track_width / 2, -p.track_width / 2])
        # Wheel centres relative to the contacts' midpoint P, and their velocities relative to P's.
        rel_v = [
            (height_rate - leg_rates[i]) * body[:, 2]
            + np.cross(omega, (height - legs[i]) * body[:, 2] + y[i] * body[:, 1])
            for i in range(2)
        ]
        r = p.wheel_radius
        spins = np.array(
            [
                ((v * heading[:, 0] + rel_v[i]) @ heading[:, 0] - r * omega @ heading[:, 1])
                / (r * body[:, 1] @ heading[:, 1])
                for i in range(2)
            ]
        )
        side = -r * np.mean([(omega + s * body[:, 1]) @ heading[:, 0] for s in spins])
        return heading, body, omega, legs, leg_rates, spins, v * heading[:, 0] + side * heading[:, 1]

    def full(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of a reduced state (wheel angles as settled)."""
        p, lay = self.p, self.layout
        heading, body, omega, legs, leg_rates, spins, v_p = self._wheel_terms(z)
        qpos = self.qpos0.copy()
        height, height_rate = z[3], z[8]
        qpos[:3] = (
            z[0] * heading[:, 0]
            + (p.hip_to_axle + height) * body[:, 2]
            + (p.wheel_radius + self.sink) * np.array([0, 0, 1.0])
        )
        mujoco.mju_mat2Quat(qpos[3:7], body.ravel())
        qpos[lay.leg_qpos] = legs
        qvel = np.zeros(self.model.nv)
        qvel[:3] = v_p + height_rate * body[:, 2] + (p.hip_to_axle + height) * np.cross(omega, body[:, 2])
        qvel[3:6] = body.T @ omega
        qvel[lay.leg_qvel] = leg_rates
        qvel[lay.wheel_qvel] = spins
        return qpos, qvel

    def reduced(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """The reduced state read from (qpos, qvel)."""
        p, lay = self.p, self.layout
        yaw, pitch, roll = _euler(qpos[3:7])
        heading, pitched, body = _frames(yaw, pitch, roll)
        height = float(qpos[lay.leg_qpos].mean())
        omega = body @ qvel[3:6]
        rates = np.linalg.solve(np.column_stack([[0, 0, 1.0], heading[:, 1], pitched[:, 0]]), omega)
        midpoint = qpos[:3] - (p.hip_to_axle + height) * body[:, 2]
        v_mid = (
            qvel[:3]
            - qvel[lay.leg_qvel].mean() * body[:, 2]
            + np.cross(omega, -(p.hip_to_axle + height) * body[:, 2])
        )
        return np.array(
            [
                midpoint @ heading[:, 0],
                pitch,
                yaw,
                height,
                roll,
                v_mid @ heading[:, 0],
                rates[1],
                rates[0],
                qvel[lay.leg_qvel].mean(),
                rates[2],
            ]
        )


def settle(model: mujoco.MjModel, height: float, leg_diff: float, settle_s: float = 2.0) -> mujoco.MjData:
    """Data standing still, the leg targets at height +- leg_diff / 2 (left longer: right side down)."""
    layout = Layout.of(model)
    data = mujoco.MjData(model)
    data.qpos[:] = upright_qpos(model, height)
    data.ctrl[layout.leg_act] = (height + leg_diff / 2, height - leg_diff / 2)
    # Fore-aft symmetric: from upright it stays upright while the legs and contacts settle.
    for _ in range(int(settle_s / model.opt.timestep)):
        mujoco.mj_step(model, data)
    data.qvel[:] = 0
    data.qpos[:2] = 0
    mujoco.mj_forward(model, data)
    return data


def fd_linearization(model: mujoco.MjModel, height: float, leg_diff: float):
    """(A [10, 10], B [10, 4], settled reduced state) from finite differences of MuJoCo's step."""
    data = settle(model, height, leg_diff)
    emb = Embedding(model, data)
    z0 = emb.reduced(data.qpos, data.qvel)
    nv, eps = model.nv, 1e-6

    embed = np.zeros((2 * nv, 10))
    for j in range(10):
        dz = np.zeros(10)
        dz[j] = eps
        (qp, vp), (qm, vm) = emb.full(z0 + dz), emb.full(z0 - dz)
        tangent = np.zeros(nv)
        mujoco.mj_differentiatePos(model, tangent, 2 * eps, qm, qp)
        embed[:, j] = np.concatenate([tangent, (vp - vm) / (2 * eps)])
    project = np.zeros((10, 2 * nv))
    for j in range(2 * nv):
        dx = np.zeros(2 * nv)
        dx[j] = eps
        qp, qm = data.qpos.copy(), data.qpos.copy()
        mujoco.mj_integratePos(model, qp, dx[:nv], 1)
        mujoco.mj_integratePos(model, qm, -dx[:nv], 1)
        zp, zm = emb.reduced(qp, data.qvel + dx[nv:]), emb.reduced(qm, data.qvel - dx[nv:])
        project[:, j] = (zp - zm) / (2 * eps)

    a_full = np.zeros((2 * nv, 2 * nv))
    b_full = np.zeros((2 * nv, model.nu))
    mujoco.mjd_transitionFD(model, data, 1e-6, True, a_full, b_full, None, None)
    dt = model.opt.timestep
    a = (project @ a_full @ embed - np.eye(10)) / dt
    b = project @ b_full / dt
    a[:5] = np.hstack([np.zeros((5, 5)), np.eye(5)])  # position rows: the coordinates' rates by definition
    b[:5] = 0
    return a, b, z0
