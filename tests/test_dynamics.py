"""The analytic Lagrange model against MuJoCo's own finite-difference linearization."""

import numpy as np
import pytest
from mujoco_linearization import fd_linearization

from twowheel.envs import dynamics, robot

MODEL = robot.load_model()


@pytest.mark.parametrize("leg", [0.02, 0.075, 0.14])
def test_analytic_matches_mujoco_linearization(leg):
    a_fd, b_fd, settled = fd_linearization(MODEL, leg)
    a, b = dynamics.linearize(robot.params_at(MODEL, settled))
    # The entries that matter: gravity -> (x'', pitch''), and every input gain.
    for row, col in [(3, 1), (4, 1)]:
        assert a[row, col] == pytest.approx(a_fd[row, col], rel=0.05), (row, col)
    np.testing.assert_allclose(b[3:], b_fd[3:], rtol=0.05)
    # Damping couplings come from the wheel friction; contact slip adds a little in MuJoCo.
    np.testing.assert_allclose(a[3:, 3:], a_fd[3:, 3:], rtol=0.10, atol=0.02)
    # Decoupled: pitch/forward do not feel yaw and vice versa.
    assert np.abs(a_fd[5, [1, 3, 4]]).max() < 1e-3 and np.abs(a_fd[3:5, 5]).max() < 1e-3


def test_parameters_come_from_the_mjcf():
    p = robot.params_at(MODEL, 0.1)
    wheel = MODEL.body("wheel_L").id
    assert p.wheel_mass == MODEL.body_mass[wheel]
    assert p.body_mass + 2 * p.wheel_mass == pytest.approx(MODEL.body_mass.sum())
    # Extending the legs by 0.1 m lifts the base (the legs stay with the axles): the upper body's
    # COM rises by 0.1 m times the base's share of its mass.
    p2 = robot.params_at(MODEL, 0.0)
    share = MODEL.body_mass[MODEL.body("base").id] / p.body_mass
    assert p.com_height - p2.com_height == pytest.approx(0.1 * share, rel=1e-6)


def test_nonlinear_model_is_consistent_with_its_linearization():
    p = robot.params_at(MODEL, 0.05)
    a, b = dynamics.linearize(p)
    x = np.array([0.0, 0.01, 0.0, 0.02, -0.01, 0.03])
    tau = np.array([0.1, -0.05])
    np.testing.assert_allclose(dynamics.acceleration(p, x, tau), (a @ x + b @ tau)[3:], rtol=1e-2)
    # Upright at rest is an equilibrium; tilted forward it falls forward.
    np.testing.assert_allclose(dynamics.acceleration(p, np.zeros(6), np.zeros(2)), 0, atol=1e-12)
    assert dynamics.acceleration(p, np.array([0, 0.1, 0, 0, 0, 0]), np.zeros(2))[1] > 0


@pytest.mark.parametrize("leg", [0.0, 0.075, 0.15])
def test_docs_closed_forms_are_the_derivations(leg):
    """docs/model.md's M0, gravity, damping and T^T are what sympy's Lagrange derivation linearizes to."""
    p = robot.params_at(robot.load_model(), leg)
    a, b = dynamics.linearize(p)
    r, d, m_w, m_b, l = p.wheel_radius, p.track_width, p.wheel_mass, p.body_mass, p.com_height
    i_yy, i_zz = p.body_inertia[1:]
    wheel = m_w + p.wheel_inertia_axle / r**2
    mass = np.array(
        [
            [m_b + 2 * wheel, m_b * l, 0.0],
            [m_b * l, m_b * l**2 + i_yy, 0.0],
            [0.0, 0.0, i_zz + 2 * p.wheel_inertia_diam + wheel * d**2 / 2],
        ]
    )
    t = np.array([[1 / r, -1.0, -d / (2 * r)], [1 / r, -1.0, d / (2 * r)]])  # d(q_L, q_R)/du
    gravity = np.diag([0.0, m_b * p.g * l, 0.0])
    np.testing.assert_allclose(a[3:, :3], np.linalg.solve(mass, gravity), atol=1e-9)
    np.testing.assert_allclose(a[3:, 3:], np.linalg.solve(mass, -p.wheel_damping * t.T @ t), atol=1e-9)
    np.testing.assert_allclose(b[3:], np.linalg.solve(mass, t.T), atol=1e-9)
