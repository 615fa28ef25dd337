"""The LQR baseline in C MuJoCo at the control rate, with torque saturation."""

import mujoco
import numpy as np
import pytest
from mujoco_linearization import standing_state

from twowheel.envs import robot, sensors
from twowheel.train.laws.lqr import GainSchedule, closed_loop_poles, discretize, weights

MODEL = robot.load_model()
LAYOUT = robot.Layout.of(MODEL)
SCHEDULE = GainSchedule.design(MODEL, robot.CONTROL_DT)


def simulate(tilt_deg: float, leg: float, v_cmd: float = 0.0, seconds: float = 5.0):
    """Run the LQR from a tilt; returns (final pitch, base x travelled, final speed, peak torque)."""
    data = standing_state(MODEL, leg)
    p = robot.params_at(MODEL, float(data.qpos[LAYOUT.leg_qpos].mean()))
    th = np.deg2rad(tilt_deg)  # rotate the body about the axle, wheels stay where they are
    data.qpos[3:7] = [np.cos(th / 2), 0, np.sin(th / 2), 0]
    data.qpos[0] = p.base_height * np.sin(th)
    data.qpos[2] = p.wheel_radius + p.base_height * np.cos(th)
    data.qpos[LAYOUT.wheel_qpos] = -th
    mujoco.mj_forward(MODEL, data)
    x_ref = sensors.odometry(np, data.qpos, LAYOUT, p.wheel_radius)
    substeps = round(robot.CONTROL_DT / MODEL.opt.timestep)
    peak = 0.0
    for _ in range(int(seconds / robot.CONTROL_DT)):
        pitch, _, yaw = sensors.pitch_roll_yaw(np, data.qpos[3:7])
        state = [
            sensors.odometry(np, data.qpos, LAYOUT, p.wheel_radius),
            pitch,
            yaw,
            sensors.forward_speed(np, data.qvel, LAYOUT, p.wheel_radius),
            data.qvel[4],
            data.qvel[5],
        ]
        x_ref += v_cmd * robot.CONTROL_DT
        tau = SCHEDULE.torques(state, [x_ref, 0, 0, v_cmd, 0, 0], data.qpos[LAYOUT.leg_qpos].mean())
        peak = max(peak, np.abs(tau).max())
        data.ctrl[LAYOUT.wheel_act] = tau
        data.ctrl[LAYOUT.leg_act] = leg
        for _ in range(substeps):
            mujoco.mj_step(MODEL, data)
    speed = sensors.forward_speed(np, data.qvel, LAYOUT, p.wheel_radius)
    return pitch, data.qpos[0], speed, peak


@pytest.mark.parametrize("leg", [0.02, 0.08, 0.15])
@pytest.mark.parametrize("tilt", [10.0, -10.0])
def test_recovers_from_10_degrees_and_returns_home(tilt, leg):
    pitch, x, _, peak = simulate(tilt, leg)
    assert abs(pitch) < np.deg2rad(0.5)
    assert abs(x) < 0.05
    assert peak <= SCHEDULE.torque_limit


def test_large_tilt_uses_saturated_torque_and_still_recovers():
    pitch, x, _, peak = simulate(20.0, 0.08, seconds=6.0)
    assert peak == pytest.approx(SCHEDULE.torque_limit)
    assert abs(pitch) < np.deg2rad(0.5) and abs(x) < 0.05


def test_tracks_half_a_metre_per_second():
    pitch, x, speed, _ = simulate(0.0, 0.08, v_cmd=0.5, seconds=6.0)
    assert speed == pytest.approx(0.5, abs=0.02)
    assert x == pytest.approx(0.5 * 6.0, abs=0.1)
    assert abs(pitch) < np.deg2rad(2)


@pytest.mark.parametrize("leg", [0.0, 0.075, 0.15])
def test_every_scheduled_gain_is_stabilizing(leg):
    from twowheel.envs import dynamics

    a, b = dynamics.linearize(robot.params_at(MODEL, leg))
    assert np.abs(closed_loop_poles(a, b, SCHEDULE.gain(leg), robot.CONTROL_DT)).max() < 1
    # The schedule's gain is the limit of the Riccati recursion itself (value iteration, not
    # scipy's DARE solver): the gain of an ever longer horizon.
    ad, bd = discretize(a, b, robot.CONTROL_DT)
    q, r = weights()
    p = q.copy()
    for _ in range(5000):
        k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        p = q + ad.T @ p @ (ad - bd @ k)
    np.testing.assert_allclose(SCHEDULE.gain(leg), k, rtol=1e-6, atol=1e-9 * np.abs(k).max())
