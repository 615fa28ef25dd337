"""The commanded position and heading: integrated commands, held on a leash of the robot's (anti-windup)."""

import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import sensors, task
from twowheel.envs.robot import load_model

MODEL = load_model()


def _spec(leash):
    return task.TaskSpec.build(envs.resolve_config("drive", {"reference_leash": leash}), MODEL)


def _reading(odometry, yaw):
    z = np.zeros_like(np.asarray(odometry, float))
    yaw, odometry = np.asarray(yaw, float), np.asarray(odometry, float)
    return sensors.Reading(rotation=z, gravity=z, pitch=z, roll=z, yaw=yaw, odometry=odometry, speed=z)


def test_a_robot_on_its_reference_sees_the_command_integrated():
    spec = _spec([0.25, 0.5])
    dt = spec.cfg.ctrl_dt
    pos, yaw = task.references(np, spec, _reading(0.1, 0.2), 0.1, 0.2, np.array([0.5, -1.0, 0.08]))
    assert pos == pytest.approx(0.1 + 0.5 * dt) and yaw == pytest.approx(0.2 - 1.0 * dt)


@pytest.mark.parametrize("leash", [[0.25, 0.5], [1.0, 2.0]])
def test_a_lagging_robot_keeps_its_reference_within_the_leash(leash):
    """Standing still under a 1 m/s, 2 rad/s command for 5 s: the references stop a leash ahead."""
    spec = _spec(leash)
    pos, yaw = np.zeros(3), np.array([0.0, 3.0, -3.0])  # headings near +-pi: the leash wraps
    odo, heading = np.zeros(3), yaw.copy()
    for _ in range(250):
        pos, yaw = task.references(np, spec, _reading(odo, heading), pos, yaw, np.array([1.0, 2.0, 0.08]))
    assert np.allclose(pos, leash[0])
    assert np.allclose(sensors.wrap_angle(np, yaw - heading), leash[1])


def test_the_leash_is_validated():
    cfg = envs.resolve_config("drive", {"reference_leash": [0.0, 1.0]})
    assert envs.config_problem(cfg)[0] == "reference_leash"
