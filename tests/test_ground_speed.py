"""The reward's speed and travel are the axle's true ones, which a spinning wheel cannot fake."""

import gymnasium
import mujoco
import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import task, tasks, transition
from twowheel.envs.robot import load_model
from twowheel.train.laws.lqr import LQRPolicy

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
    down = np.array([0.0, 0.0, -1.0])
    reading = task.read(np, SPEC, data.qpos, data.qvel, down)
    want = _axle_velocity(data)[:2] @ [np.cos(reading.yaw), np.sin(reading.yaw)]
    got = task.ground_speed(np, SPEC, reading, data.qpos, data.qvel)
    assert got == pytest.approx(want, abs=1e-9)
    qpos, qvel = np.stack([data.qpos] * 3), np.stack([data.qvel] * 3)
    batch = task.ground_speed(np, SPEC, task.read(np, SPEC, qpos, qvel, down), qpos, qvel)
    assert batch.shape == (3,) and np.allclose(batch, want)  # leading batch dims, as the envs use


def _drive_terms(reading, qpos, qvel, command) -> dict:
    """Drive's reward terms of a state, its actions and references at zero, with `command`."""
    still, queue = np.zeros(4), np.zeros((1, MODEL.nu))
    carry = transition.Carry(command, 0.0, 0.0, np.zeros(2), 0.0, still, queue, 1.0, np.zeros(task.OBS_SIZE))
    speed = task.ground_speed(np, SPEC, reading, qpos, qvel)
    ctx = task.Step(np, SPEC, reading, qpos, qvel, carry, still, still, speed, fell=False)
    return tasks.get("drive").terms(ctx)


def test_a_wheel_spinning_in_the_air_is_no_speed():
    """Held still with the left wheel spinning: the encoders say 0.8 m/s, the reward must not."""
    qpos, qvel = MODEL.qpos0.copy(), np.zeros(MODEL.nv)
    qpos[2] = 0.6  # lifted clear of the floor
    qvel[SPEC.layout.wheel_qvel[0]] = 20.0  # rad/s
    down = np.array([0.0, 0.0, -1.0])
    reading = task.read(np, SPEC, qpos, qvel, down)
    assert reading.speed == pytest.approx(0.8)  # the estimate is fooled (r = 0.08 m, mean of two)
    assert task.ground_speed(np, SPEC, reading, qpos, qvel) == pytest.approx(0.0, abs=1e-12)
    terms = _drive_terms(reading, qpos, qvel, np.array([0.8, 0.0, 0.08]))
    assert terms["speed"] < 1e-4  # commanded 0.8 m/s and standing: no speed reward (the estimate: 1)
    assert terms["slip"] == pytest.approx(-(0.8**2))  # and the spin itself costs: encoders minus truth


def test_rolling_without_slip_costs_nothing():
    """Rolling on the floor (the reset's own consistent start): encoders and truth agree."""
    qpos, qvel, _, _ = task.reset_state(
        np, SPEC, MODEL.nq, MODEL.nv, MODEL.qpos0, np.array([0.3, 0.9, 0.8, 0.2, 0.7, 0.5, 0.0]),
        np.array([0.0, 0.0, -1.0]),
    )  # fmt: skip
    reading = task.read(np, SPEC, qpos, qvel, np.array([0.0, 0.0, -1.0]))
    terms = _drive_terms(reading, qpos, qvel, np.zeros(3))
    assert abs(reading.speed) > 0.1 and terms["slip"] == pytest.approx(0.0, abs=1e-9)


def test_travel_is_the_axles_displacement_along_the_heading():
    """Wheels spun in place move no travel; the base carried along its heading does, 1:1."""
    rng = np.random.default_rng(0)
    qpos = MODEL.qpos0.copy()
    quat = np.array([1.0, 0.02, 0.1, 0.3])  # pitched, slightly rolled, turned
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[SPEC.layout.leg_qpos] = [0.05, 0.09]
    down, cmd = np.array([0.0, 0.0, -1.0]), np.zeros(3)
    reading = task.read(np, SPEC, qpos, np.zeros(MODEL.nv), down)
    axle0 = task.axle_xy(SPEC, reading, qpos)
    spun = qpos.copy()
    spun[SPEC.layout.wheel_qpos] += rng.uniform(5, 10, 2)  # the odometry says ~0.6 m
    assert task.travel_error(np, SPEC, reading, spun, axle0, 0.0, cmd)[1] == pytest.approx(0.0, abs=1e-12)
    carried = qpos.copy()
    carried[:2] += 0.1 * np.array([np.cos(reading.yaw), np.sin(reading.yaw)])
    axle, err = task.travel_error(np, SPEC, reading, carried, axle0, 0.02, cmd)
    assert err == pytest.approx(0.12) and np.allclose(axle - axle0, carried[:2] - qpos[:2])
    # A command moves the reference: 0.5 m/s over one control period is 1 cm more to go.
    _, err = task.travel_error(np, SPEC, reading, qpos, axle0, 0.0, np.array([0.5, 0.0, 0.08]))
    assert err == pytest.approx(-0.5 * SPEC.cfg.ctrl_dt)
    _, err = task.travel_error(np, SPEC, reading, carried, axle0, 0.2, cmd)  # past the leash: held there
    assert err == pytest.approx(SPEC.cfg.reference_leash[0])


def test_travel_error_is_the_odometrys_while_the_wheels_grip():
    """The LQR driving a tilted start back on C MuJoCo: past the first step's slip (the start's big
    torque), truth and encoders agree to 3 mm over 3 s (measured: 2.1 mm; the episode's draw
    shifts the COM 0.9 cm forward, 1.5 cm sideways). No leash, so neither error is clipped."""
    env = gymnasium.make(
        "TwoWheel-Balance-v0",
        push_interval_s=0.0,
        latency_substeps_max=0,
        reference_leash=[10.0, 3.2],
        init_pitch_deg=15.0,  # the start below: 13.5 deg
    ).unwrapped
    lqr = LQRPolicy.build(MODEL, env.cfg.ctrl_dt)
    obs, _ = env.reset(seed=3, options={"start": np.array([0.95, 0.9, 0.9, 0.3, 0.5, 0.5, 0.0])})
    gaps, moved = [], 0.0
    for _ in range(150):
        obs, *_ = env.step(lqr.act(np, obs.astype(np.float64)))
        odometry = task.read(np, env.task_spec, env.data.qpos, env.data.qvel, env.down).odometry
        gaps.append(env.travel_error - (odometry - env.pos_ref))
        moved = max(moved, abs(env.travel_error))
    drift = np.abs(np.array(gaps) - gaps[0]).max()
    assert moved > 0.2 and drift < 0.003, (moved, drift)
