"""The full model: legs and roll free, derived with sympy (Kane's method); linearized A, B.

Coordinates: forward travel x (not in the dynamics), pitch theta (about the pitched frame's y,
positive = top forward), heading psi, height h (the mean leg slide, positive = extended) and roll
phi (about the body's x, positive = left side up, MuJoCo's sense). Both wheels stay on the ground,
so with the wheel centres at (0, +-d/2, -(c + d_i)) in the base frame and the wheels spheres of
radius r, roll and legs are one coordinate (holonomic):

    tan phi = (d_L - d_R) / d,   d_{L,R} = h +- (d / 2) tan phi,   base origin = P + (c + h) z_B + r z_N

where P is the midpoint of the two contact points. Orientation: yaw about z_N, then pitch, then
roll (MuJoCo's free joint, ZYX). Roll is the coordinate rather than the leg difference: the
rotations stay plain sines and cosines, which keeps the derivation small enough to run in seconds.

Generalized speeds u = (v, theta', psi', h', phi'), v the forward speed of P. The wheels roll:
- each wheel's contact point has no forward velocity: this gives the wheel's spin s_i relative
  to its leg, s_i = (v_Wi . x_H - r w_B . y_H) / (r y_B . y_H), what the motor sees;
- the contacts' midpoint does not slip sideways: P moves sideways at -r (mean wheel w . x_H),
  the spheres rolling sideways as the body rolls. Both contacts cannot also hold still sideways
  while the roll changes (their distance, sqrt(d^2 + (d_L - d_R)^2), changes with it): the model
  lets them part symmetrically without friction. About level that is of second order; at a held
  leg difference MuJoCo's friction resists it and damps the roll mode more (docs/model.md).

Bodies (masses and inertias from the MJCF, envs/robot.py `LeggedParams`): the base; each leg,
sliding along -z_B; each wheel, spinning about y_B at its leg's end. Forces: gravity; wheel torques
tau_i between wheel and leg, with the joint's viscous damping b; leg forces between base and leg
from the MJCF's position servos, F_i = kp (target_i - d_i) - (kv + b_leg) d_i' (within their
force range, as linearization assumes). Kane's equations, sum over bodies of
(F - m a) . dv/du_r + (T - dH/dt) . dw/du_r = 0, give M(q) u' = f(q, u, inputs).

Linearized about a steady motion at any height, roll, speed and yaw rate: in a turn the leg
targets that hold the roll carry the centrifugal moment (the outer one higher), and the roll
acceleration gains the terms in speed and yaw rate a lean into the turn would use. The equations
and where they differ from the design notes: docs/model.md.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.optimize
import sympy as sp
import sympy.physics.vector as spv

from .robot import LeggedParams

STATE = ("x", "pitch", "yaw", "height", "roll", "v", "pitch_rate", "yaw_rate", "height_rate", "roll_rate")
INPUTS = ("tau_wheel_L", "tau_wheel_R", "leg_target_L", "leg_target_R")

_PARAMS = sp.symbols("g r d c m_w I_wa I_wd b m_b I_bx I_by I_bz m_l I_lx I_ly I_lz e_l kp kv", real=True)


def _param_values(p: LeggedParams) -> list[float]:
    return [
        p.g, p.wheel_radius, p.track_width, p.hip_to_axle, p.wheel_mass, p.wheel_inertia_axle,
        p.wheel_inertia_diam, p.wheel_damping, p.base_mass, *p.base_inertia, p.leg_mass,
        *p.leg_inertia, p.leg_com_above_axle, p.leg_kp, p.leg_kv,
    ]  # fmt: skip


@functools.cache
def equations_of_motion() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """Symbolic (q, u, inputs, M, f) of the full model, M(q) u' = f(q, u, inputs), by Kane's method."""
    g, r, d, c, m_w, i_wa, i_wd, b, m_b, i_bx, i_by, i_bz, m_l, i_lx, i_ly, i_lz, e_l, kp, kv = _PARAMS
    th, psi, h, phi = spv.dynamicsymbols("theta psi h phi")
    v, w_th, w_psi, u_h, u_phi = spv.dynamicsymbols("v w_theta w_psi u_h u_phi")
    tau = sp.symbols("tau_L tau_R target_L target_R", real=True)
    q, u = [th, psi, h, phi], [v, w_th, w_psi, u_h, u_phi]
    t = spv.dynamicsymbols._t
    to_speeds = {th.diff(t): w_th, psi.diff(t): w_psi, h.diff(t): u_h, phi.diff(t): u_phi}

    n = spv.ReferenceFrame("N")
    heading = n.orientnew("H", "Axis", (psi, n.z))
    pitched = heading.orientnew("P", "Axis", (th, heading.y))
    body = pitched.orientnew("B", "Axis", (phi, pitched.x))
    w_body = body.ang_vel_in(n).xreplace(to_speeds)

    def vel(rel: spv.Vector, v_p: spv.Vector) -> spv.Vector:
        """Velocity in N of the point P + rel, P moving at v_p."""
        return v_p + rel.dt(n).xreplace(to_speeds)

    d_l, d_r = h + d / 2 * sp.tan(phi), h - d / 2 * sp.tan(phi)
    u_l, u_r = (x.diff(t).xreplace(to_speeds) for x in (d_l, d_r))
    legs = [(d_l, u_l, tau[0], tau[2], d / 2), (d_r, u_r, tau[1], tau[3], -d / 2)]
    # Wheel spins from the forward rolling constraint (P's sideways speed does not enter it).
    spins = []
    for d_i, _, _, _, y_i in legs:
        v_wheel = vel((h - d_i) * body.z + y_i * body.y, v * heading.x)
        spins.append((v_wheel.dot(heading.x) - r * w_body.dot(heading.y)) / (r * body.y.dot(heading.y)))
    w_wheels = [w_body + s * body.y for s in spins]
    v_side = -r * (w_wheels[0] + w_wheels[1]).dot(heading.x) / 2
    v_p = v * heading.x + v_side * heading.y

    # Bodies as (mass, COM velocity, angular velocity, inertia dyadic about the COM).
    def inertia(ixx, iyy, izz) -> spv.Dyadic:
        return ixx * (body.x | body.x) + iyy * (body.y | body.y) + izz * (body.z | body.z)

    parts = [(m_b, vel((c + h) * body.z + r * n.z, v_p), w_body, inertia(i_bx, i_by, i_bz))]
    for (d_i, _, _, _, y_i), w_wheel in zip(legs, w_wheels):
        axle = (h - d_i) * body.z + y_i * body.y + r * n.z
        parts.append((m_l, vel(axle + e_l * body.z, v_p), w_body, inertia(i_lx, i_ly, i_lz)))
        parts.append((m_w, vel(axle, v_p), w_wheel, inertia(i_wd, i_wa, i_wd)))

    # Joint loads (generalized force = load times the joint rate's partial): wheel torques with the
    # joints' damping, leg servo forces.
    joints = [(tq - b * s, s) for (_, _, tq, _, _), s in zip(legs, spins)]
    joints += [(kp * (tgt - d_i) - kv * u_i, u_i) for d_i, u_i, _, tgt, _ in legs]
    # Inertia terms per body: the COM's acceleration and the rate of the angular momentum about it.
    inertial = [
        (v_c.dt(n).xreplace(to_speeds), inertia.dot(w).dt(n).xreplace(to_speeds))
        for _, v_c, w, inertia in parts
    ]
    eqs = []
    for u_k in u:
        total = sum(load * rate.diff(u_k) for load, rate in joints)
        for (m, v_c, w, _), (accel, momentum_rate) in zip(parts, inertial):
            total += (-m * g * n.z - m * accel).dot(v_c.diff(u_k, n)) - momentum_rate.dot(w.diff(u_k, n))
        eqs.append(total)

    # Plain symbols for q, u and u' (xreplace: structural, far faster than subs on these sizes).
    qs, us = sp.symbols("theta psi h phi"), sp.symbols("v w_theta w_psi u_h u_phi")
    uds = sp.symbols("vd w_thetad w_psid u_hd u_phid")
    plain = {**{s.diff(t): a for s, a in zip(u, uds)}, **dict(zip(u, us)), **dict(zip(q, qs))}
    eqs = sp.Matrix(eqs).xreplace(plain)
    mass = eqs.jacobian(uds)
    force = -eqs.xreplace(dict.fromkeys(uds, 0))
    return sp.Matrix(qs), sp.Matrix(us), sp.Matrix(tau), mass, force


@functools.cache
def _acceleration_fn():
    """Lambdified u'(params, q, u, inputs), solving M u' = f."""
    q, u, inputs, mass, force = equations_of_motion()
    args = [*_PARAMS, *q, *u, *inputs]
    mass_fn = sp.lambdify(args, mass, "numpy", cse=True)
    force_fn = sp.lambdify(args, force, "numpy", cse=True)
    return lambda *a: np.linalg.solve(mass_fn(*a), force_fn(*a).ravel())


def acceleration(p: LeggedParams, state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Nonlinear (v', pitch'', yaw'', height'', roll'') at a state (order STATE) under INPUTS."""
    z = np.asarray(state, dtype=float)
    q = (z[1], z[2], z[3], z[4])  # pitch, yaw, height, roll (x is not in the dynamics)
    return _acceleration_fn()(*_param_values(p), *q, *z[5:], *np.asarray(inputs, dtype=float))


def steady_inputs(
    p: LeggedParams, height: float, speed: float = 0.0, yaw_rate: float = 0.0, roll: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(state, inputs) of the steady motion at a height, speed, yaw rate and roll: the pitch, wheel
    torques and leg targets that hold it (wheel damping, the turn's roll moment, the legs' sag)."""

    def residual(x):
        state = np.array([0, x[0], 0, height, roll, speed, 0, yaw_rate, 0, 0])
        return acceleration(p, state, x[1:])

    guess = np.array([0.0, 0.0, 0.0, height, height])
    sol = scipy.optimize.root(residual, guess, method="hybr", tol=1e-13).x
    if np.abs(residual(sol)).max() > 1e-9:
        raise ValueError(f"no steady motion at height {height}, speed {speed}, yaw rate {yaw_rate}")
    return np.array([0, sol[0], 0, height, roll, speed, 0, yaw_rate, 0, 0]), sol[1:]


def linearize(
    p: LeggedParams,
    height: float,
    speed: float = 0.0,
    yaw_rate: float = 0.0,
    roll: float = 0.0,
    eps: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time A [10, 10] and B [10, 4] about a steady motion (steady_inputs); order STATE,
    INPUTS. Central differences of the nonlinear model: its terms are smooth, so the step's
    truncation error is ~eps^2 relative, far below what any use of A and B resolves."""
    state, inputs = steady_inputs(p, height, speed, yaw_rate, roll)
    a, b = np.zeros((10, 10)), np.zeros((10, 4))
    a[:5, 5:] = np.eye(5)
    for j in range(1, 10):
        dz = np.zeros(10)
        dz[j] = eps
        a[5:, j] = (acceleration(p, state + dz, inputs) - acceleration(p, state - dz, inputs)) / (2 * eps)
    for j in range(4):
        du = np.zeros(4)
        du[j] = eps
        b[5:, j] = (acceleration(p, state, inputs + du) - acceleration(p, state, inputs - du)) / (2 * eps)
    return a, b
