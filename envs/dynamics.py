"""Lagrange model of the robot with the legs held (3 DOF), derived with sympy; linearized A, B.

Coordinates u = (x, theta, psi): forward travel of the axle midpoint, body pitch (positive = top
forward, about the axle), heading (positive = turning left). The base and both legs move as one
rigid "upper body" (mass m_B, COM at height l above the axle, inertia I_B about its COM); each
wheel (mass m_w, inertia I_wa about the axle, I_wd about a diameter) rolls without slipping.
Wheel joint angles are relative to the leg, as the motors see them:

    q_R = (x + psi d/2) / r - theta,   q_L = (x - psi d/2) / r - theta   (d = track width)

    T = dq/du = [[1/r, -1,  d/(2r)],
                 [1/r, -1, -d/(2r)]]         generalized forces  gamma = T^T (tau - b dq/dt)

so a wheel torque pushes the robot forward (1/r) and pitches the body back (-1: the reaction
torque on the body), and the difference of the torques turns it. Energies:

    K = sum_i [m_w v_i^2 / 2 + I_wa (v_i / r)^2 / 2 + I_wd psi'^2 / 2]      v_{R,L} = x' +- d psi'/2
      + m_B |v_B|^2 / 2 + (I_xx psi'^2 sin^2 theta + I_yy theta'^2 + I_zz psi'^2 cos^2 theta) / 2
      v_B = (x' + l theta' cos theta,  l psi' sin theta,  -l theta' sin theta)    (heading frame)
    V = m_B g l cos theta

The equations, their source and where they differ from the robot's design notes: docs/model.md.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from .robot import Params

STATE = ("x", "pitch", "yaw", "v", "pitch_rate", "yaw_rate")
INPUTS = ("tau_wheel_L", "tau_wheel_R")

_PARAMS = sp.symbols("g r d m_w I_wa I_wd b m_B l I_xx I_yy I_zz", real=True)


def _param_values(p: Params) -> list[float]:
    ixx, iyy, izz = p.body_inertia
    return [
        p.g,
        p.wheel_radius,
        p.track_width,
        p.wheel_mass,
        p.wheel_inertia_axle,
        p.wheel_inertia_diam,
        p.wheel_damping,
        p.body_mass,
        p.com_height,
        ixx,
        iyy,
        izz,
    ]


@functools.cache
def equations_of_motion() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """Symbolic (q, qd, tau, M, f) of the legs-held model, M(q) qdd = f(q, qd, tau), by Lagrange."""
    g, r, d, m_w, i_wa, i_wd, b, m_b, l, i_xx, i_yy, i_zz = _PARAMS
    t = sp.symbols("t")
    x, th, psi = (sp.Function(n)(t) for n in ("x", "theta", "psi"))
    q = sp.Matrix([x, th, psi])
    qd = q.diff(t)
    tau_l, tau_r = sp.symbols("tau_L tau_R", real=True)

    v_r, v_l = qd[0] + d / 2 * qd[2], qd[0] - d / 2 * qd[2]
    k_wheels = sum(m_w * v**2 / 2 + i_wa * (v / r) ** 2 / 2 + i_wd * qd[2] ** 2 / 2 for v in (v_r, v_l))
    v_body = sp.Matrix([qd[0] + l * qd[1] * sp.cos(th), l * qd[2] * sp.sin(th), -l * qd[1] * sp.sin(th)])
    k_body = (
        m_b * v_body.dot(v_body) / 2
        + (i_xx * (qd[2] * sp.sin(th)) ** 2 + i_yy * qd[1] ** 2 + i_zz * (qd[2] * sp.cos(th)) ** 2) / 2
    )
    lagrangian = k_wheels + k_body - m_b * g * l * sp.cos(th)

    # Wheel joint angles (L, R) as functions of u; their Jacobian maps torques to gamma.
    wheel_angles = sp.Matrix([(x - psi * d / 2) / r - th, (x + psi * d / 2) / r - th])
    jac = wheel_angles.jacobian(q)
    gamma = jac.T * (sp.Matrix([tau_l, tau_r]) - b * jac * qd)

    eom = sp.Matrix([lagrangian.diff(qdi).diff(t) - lagrangian.diff(qi) for qi, qdi in zip(q, qd)])
    qdd = qd.diff(t)
    mass = eom.jacobian(qdd)
    force = gamma - (eom - mass * qdd).expand()

    # Plain symbols instead of functions of t, so the result can be differentiated and lambdified.
    qs, qds = sp.symbols("x theta psi"), sp.symbols("xd thetad psid")
    subs = {**dict(zip(qd, qds)), **dict(zip(q, qs))}
    return (sp.Matrix(qs), sp.Matrix(qds), sp.Matrix([tau_l, tau_r]), mass.subs(subs), force.subs(subs))


@functools.cache
def _numeric_fns():
    """Lambdified M(p, x), f(p, x, tau), and at rest M0(p), df/dx(p), df/dtau(p)."""
    q, qd, tau, mass, force = equations_of_motion()
    state = [*q, *qd]
    at_rest = {s: 0 for s in [*state, *tau]}
    lin = (mass.subs(at_rest), force.jacobian(state).subs(at_rest), force.jacobian(tau).subs(at_rest))
    return (
        sp.lambdify([*_PARAMS, *state], mass, "numpy"),
        sp.lambdify([*_PARAMS, *state, *tau], force, "numpy"),
        sp.lambdify(_PARAMS, lin, "numpy"),
    )


def linearize(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time A [6, 6] and B [6, 2] about upright at rest; order STATE, INPUTS.

    At the equilibrium f = 0, so d(M^-1 f) = M0^-1 df: no symbolic inverse is needed.
    """
    mass0, df_dx, df_dtau = (np.asarray(m, dtype=float) for m in _numeric_fns()[2](*_param_values(p)))
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    a[3:] = np.linalg.solve(mass0, df_dx)
    b = np.zeros((6, 2))
    b[3:] = np.linalg.solve(mass0, df_dtau)
    return a, b


def acceleration(p: Params, state: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Nonlinear (x'', theta'', psi'') at a state (order STATE) under wheel torques (L, R)."""
    mass_fn, force_fn, _ = _numeric_fns()
    vals = _param_values(p)
    mass = np.asarray(mass_fn(*vals, *state), dtype=float)
    force = np.asarray(force_fn(*vals, *state, *tau), dtype=float).ravel()
    return np.linalg.solve(mass, force)
