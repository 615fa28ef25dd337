"""The full model (legs and roll) against MuJoCo's own linearization, and against the planar model."""

import mujoco
import numpy as np
import pytest
from mujoco_full_linearization import fd_linearization

from twowheel.envs import dynamics, full_dynamics, robot

MODEL = robot.load_model()
PARAMS = robot.legged_params(MODEL)
PITCH_ACC, YAW_ACC, ROLL_ACC = 6, 7, 9  # rows of A, B (full_dynamics.STATE)
LEG_STATES = [3, 4, 8, 9]  # height, roll and their rates


def near_rigid_contacts() -> mujoco.MjModel:
    """The robot with its wheel contacts' impedance at 0.99-0.999 (the MJCF's: 0.9-0.95).

    The analytic model rolls on rigid ground. MuJoCo's soft contacts let 5-10% of a leg force sink
    the wheel into the floor within a step, which stiffens the leg modes by about as much; with the
    contacts near-rigid that goes and the derivation itself is what is compared.
    """
    model = mujoco.MjModel.from_xml_path(str(robot.MJCF_PATH))
    model.pair_solimp[:, :2] = (0.99, 0.999)
    return model


RIGID = near_rigid_contacts()


def _poles(a: np.ndarray) -> np.ndarray:
    """Nonzero eigenvalues (x and yaw are free integrators), sorted by magnitude."""
    e = np.linalg.eigvals(a)
    e = e[np.abs(e) > 0.05]
    return e[np.argsort(np.abs(e), kind="stable")]


# Both legs inside their travel at every point (the lower one at 0.03 - 0.02 less its 7 mm sag).
@pytest.mark.parametrize("height", [0.03, 0.075, 0.12])
@pytest.mark.parametrize("leg_diff", [0.0, 0.04])
def test_full_model_matches_mujoco_linearization(height, leg_diff):
    a_fd, b_fd, z0 = fd_linearization(RIGID, height, leg_diff)
    a, b = full_dynamics.linearize(PARAMS, z0[3], roll=z0[4])
    p_fd, p = _poles(a_fd), _poles(a)
    assert len(p_fd) == len(p) == 8  # pitch/drive (3), wheel damping (1), roll (2), height (2)
    rigid_body, roll_mode = [0, 1, 2, 3, 6, 7], [4, 5]
    np.testing.assert_allclose(np.abs(p[rigid_body]), np.abs(p_fd[rigid_body]), rtol=0.05)
    np.testing.assert_allclose(p.real[rigid_body], p_fd.real[rigid_body], rtol=0.10, atol=0.05)
    # Every input gain, and the roll's coupling of pitch into yaw (zero when level). Measured
    # (2026-12-24, every height and leg difference here): the wheel, pitch and yaw rows within 0.07%,
    # the height row within 2.3% (the contacts' residual sag), the roll row 2.5% level and 9-14%
    # rolled; the structural zeros are zero to 1e-19 in both.
    np.testing.assert_allclose(b[5:8], b_fd[5:8], rtol=0.005, atol=1e-6)
    np.testing.assert_allclose(b[8], b_fd[8], rtol=0.03, atol=1e-6)
    if leg_diff == 0:
        np.testing.assert_allclose(p[roll_mode], p_fd[roll_mode], rtol=0.05)
        np.testing.assert_allclose(b[ROLL_ACC], b_fd[ROLL_ACC], rtol=0.03, atol=1e-6)
    else:
        # Rolled, the wheels' distance sqrt(d^2 + leg_diff^2) changes with the roll: the model lets
        # the contacts part freely, MuJoCo's friction resists it, stiffening and damping the roll.
        np.testing.assert_allclose(np.abs(p[roll_mode]), np.abs(p_fd[roll_mode]), rtol=0.10)
        assert (p_fd.real[roll_mode] < p.real[roll_mode]).all()
        np.testing.assert_allclose(b[ROLL_ACC], b_fd[ROLL_ACC], rtol=0.15, atol=1e-6)
    assert a[YAW_ACC, 1] == pytest.approx(a_fd[YAW_ACC, 1], rel=0.10, abs=0.05)
    # Standing still the robot is symmetric fore and aft: legs and roll do not move the pitch.
    scale = np.abs(a_fd[PITCH_ACC]).max()
    for m in (a, a_fd):
        assert np.abs(m[PITCH_ACC, LEG_STATES]).max() < 1e-3 * scale
    assert np.abs(b[PITCH_ACC, 2:]).max() < 1e-6 and np.abs(b_fd[PITCH_ACC, 2:]).max() < 1e-2


def test_shipped_soft_contacts_stay_within_ten_percent():
    a_fd, _, z0 = fd_linearization(MODEL, 0.075, 0.0)
    a, _ = full_dynamics.linearize(PARAMS, z0[3], roll=z0[4])
    np.testing.assert_allclose(np.abs(_poles(a)), np.abs(_poles(a_fd)), rtol=0.10)


@pytest.mark.parametrize("leg", [0.0, 0.075, 0.15])
def test_level_and_still_it_is_the_planar_model(leg):
    """Legs held and level, the full model's (x, pitch, yaw) block is envs/dynamics.py's model."""
    a, b = full_dynamics.linearize(PARAMS, leg)
    a3, b3 = dynamics.linearize(robot.params_at(MODEL, leg))
    planar = [0, 1, 2, 5, 6, 7]
    np.testing.assert_allclose(a[np.ix_(planar, planar)], a3, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b[planar, :2], b3, rtol=1e-6, atol=1e-9)


def test_a_turn_loads_the_outer_leg_and_rolls_the_body_out():
    state, inputs = full_dynamics.steady_inputs(PARAMS, 0.075, speed=0.5, yaw_rate=1.0)
    target_l, target_r = inputs[2:]
    assert target_r > target_l  # turning left, the right leg is the outer one
    # Wheel torques: the damping at each wheel's speed, the outer wheel faster.
    r, half, b = PARAMS.wheel_radius, PARAMS.track_width / 2, PARAMS.wheel_damping
    np.testing.assert_allclose(inputs[:2], [b * (0.5 - half) / r, b * (0.5 + half) / r], rtol=0.05)
    # Faster, the centrifugal moment rolls the body out (right side down: positive roll), in
    # proportion to the yaw rate; standing still there is none.
    gains = [full_dynamics.linearize(PARAMS, 0.075, 0.5, w)[0][ROLL_ACC, 5] for w in (0.0, 0.5, 1.0)]
    assert gains[0] == pytest.approx(0, abs=1e-6)
    assert gains[2] > 0 and gains[2] == pytest.approx(2 * gains[1], rel=0.02)
    assert state[1] == pytest.approx(0, abs=1e-6)  # the pitch stays level
