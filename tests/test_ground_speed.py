"""The reward's and the eval's speed is the axle's true speed, which a spinning wheel cannot fake."""

import mujoco
import numpy as np
import pytest

import envs
from envs import task
from envs.robot import load_model

MODEL = load_model()
SPEC = task.TaskSpec.build(envs.default_config("drive"), MODEL)


def _axle_velocity(data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's own world velocity of the midpoint between the wheel centres."""
    vel = np.zeros((2, 6))
    for i, body in enumerate(SPEC.layout.wheel_bodies):
        mujoco.mj_objectVelocity(MODEL, data, mujoco.mjtObj.mjOBJ_BODY, body, vel[i], 0)
    return vel[:, 3:].mean(axis=0)


@pytest.mark.parametrize("seed", range(5))
def test_ground_speed_is_mujocos_axle_velocity_along_the_heading(seed):
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(MODEL)
    quat = rng.normal(size=4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qpos[SPEC.layout.leg_qpos] = rng.uniform(SPEC.leg_lo, SPEC.leg_hi, 2)
    data.qvel[:] = rng.normal(size=MODEL.nv)
    mujoco.mj_forward(MODEL, data)
    yaw = task.read(np, SPEC, data.qpos, data.qvel, np.array([0.0, 0.0, -1.0])).yaw
    want = _axle_velocity(data)[:2] @ [np.cos(yaw), np.sin(yaw)]
    got = task.ground_speed(np, SPEC, data.qpos, data.qvel)
    assert got == pytest.approx(want, abs=1e-9)
    batch = task.ground_speed(np, SPEC, np.stack([data.qpos] * 3), np.stack([data.qvel] * 3))
    assert batch.shape == (3,) and np.allclose(batch, want)  # leading batch dims, as the envs use


def test_a_wheel_spinning_in_the_air_is_no_speed():
    """Held still with the left wheel spinning: the encoders say 0.8 m/s, the reward must not."""
    qpos, qvel = MODEL.qpos0.copy(), np.zeros(MODEL.nv)
    qpos[2] = 0.6  # lifted clear of the floor
    qvel[SPEC.layout.wheel_qvel[0]] = 20.0  # rad/s
    down = np.array([0.0, 0.0, -1.0])
    reading = task.read(np, SPEC, qpos, qvel, down)
    assert reading.speed == pytest.approx(0.8)  # the estimate is fooled (r = 0.08 m, mean of two)
    assert task.ground_speed(np, SPEC, qpos, qvel) == pytest.approx(0.0, abs=1e-12)
    terms = task.reward_terms(
        np, SPEC, reading, qpos, qvel, np.array([0.8, 0.0, 0.08]), 0.0, 0.0, np.zeros(4), np.zeros(4), False
    )
    assert terms["speed"] < 1e-4  # commanded 0.8 m/s and standing: no speed reward (the estimate: 1)
    assert terms["speed_error"] == pytest.approx(-(0.8**2))  # the squared error: 0.8 m/s short
    assert terms["slip"] == pytest.approx(-(0.8**2))  # and the spin itself costs: encoders minus truth


def test_rolling_without_slip_costs_nothing():
    """Rolling on the floor (the reset's own consistent start): encoders and truth agree."""
    qpos, qvel, _, _ = task.reset_state(
        np, SPEC, MODEL.nq, MODEL.nv, MODEL.qpos0, np.array([0.3, 0.9, 0.8, 0.2, 0.7, 0.5, 0.0]),
        np.array([0.0, 0.0, -1.0]),
    )  # fmt: skip
    reading = task.read(np, SPEC, qpos, qvel, np.array([0.0, 0.0, -1.0]))
    terms = task.reward_terms(
        np, SPEC, reading, qpos, qvel, np.zeros(3), 0.0, 0.0, np.zeros(4), np.zeros(4), False
    )
    assert abs(reading.speed) > 0.1 and terms["slip"] == pytest.approx(0.0, abs=1e-9)
