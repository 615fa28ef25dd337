"""MuJoCo's own linearization (`mjd_transitionFD`) mapped to the analytic model's coordinates.

The full model has 10 DOF (free base, two leg slides, two wheel hinges) and soft contacts; the
analytic one has 3 (x, pitch, yaw) with rolling constraints. A reduced state is embedded in the
full tangent space as the motion that keeps the wheels rolling (E), the full model takes one step
(A_full = d x_{k+1} / d x_k at the standing equilibrium), and the result is read back (P). For
the semi-implicit Euler step, v_{k+1} = v_k + dt * a(x_k, u_k), so the velocity rows of
(P A_full E - I) / dt and P B_full / dt are the continuous-time acceleration rows of A and B.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twowheel.envs.robot import Layout, params_at, upright_qpos


def standing_state(model: mujoco.MjModel, leg: float, settle_s: float = 1.5) -> mujoco.MjData:
    """Data at the upright equilibrium: legs commanded to `leg`, contacts settled, at rest."""
    layout = Layout.of(model)
    data = mujoco.MjData(model)
    data.qpos[:] = upright_qpos(model, leg)
    data.ctrl[layout.leg_act] = leg
    # The model is symmetric fore-aft, so from exactly upright it stays upright while it settles.
    for _ in range(int(settle_s / model.opt.timestep)):
        mujoco.mj_step(model, data)
    data.qvel[:] = 0
    data.qpos[:2] = 0
    data.qpos[3:7] = (1, 0, 0, 0)
    mujoco.mj_forward(model, data)
    return data


def fd_linearization(model: mujoco.MjModel, leg: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(A [6, 6], B [6, 2], settled leg position) from finite differences of MuJoCo's step."""
    layout = Layout.of(model)
    data = standing_state(model, leg)
    settled_leg = float(data.qpos[layout.leg_qpos].mean())
    p = params_at(model, settled_leg)
    h, r, half_track = p.base_height, p.wheel_radius, p.track_width / 2
    nv = model.nv
    (wl, wr), (al, ar) = layout.wheel_qvel, layout.wheel_act

    # E: reduced (x, pitch, yaw) -> full tangent (positions and velocities alike). Free-joint
    # dofs: 0..2 translation (world), 3..5 rotation (local = world when upright).
    embed = np.zeros((nv, 3))
    embed[0, 0], embed[wl, 0], embed[wr, 0] = 1, 1 / r, 1 / r  # roll forward
    embed[4, 1], embed[0, 1], embed[wl, 1], embed[wr, 1] = 1, h, -1, -1  # pitch about the axle
    embed[5, 2], embed[wl, 2], embed[wr, 2] = 1, -half_track / r, half_track / r  # turn on the spot
    project = np.zeros((3, nv))
    project[0, 0], project[0, 4] = 1, -h
    project[1, 4] = project[2, 5] = 1

    a_full = np.zeros((2 * nv, 2 * nv))
    b_full = np.zeros((2 * nv, model.nu))
    mujoco.mjd_transitionFD(model, data, 1e-6, True, a_full, b_full, None, None)
    e_big = np.block([[embed, np.zeros((nv, 3))], [np.zeros((nv, 3)), embed]])
    p_big = np.block([[project, np.zeros((3, nv))], [np.zeros((3, nv)), project]])
    dt = model.opt.timestep
    a = (p_big @ a_full @ e_big - np.eye(6)) / dt
    b = p_big @ b_full[:, [al, ar]] / dt
    a[:3] = np.hstack([np.zeros((3, 3)), np.eye(3)])  # position rows: x' = v by definition
    b[:3] = 0
    return a, b, settled_leg
