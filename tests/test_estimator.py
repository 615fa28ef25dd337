"""The planar classical controller `lqr-planar`: its Kalman filter, its held legs and its torch export."""

import gymnasium
import mujoco
import numpy as np
import pytest
import torch
from one_law import step_three_backends
from torch_only import run_torch_only

from twowheel import envs  # noqa: F401  (registers the envs)
from twowheel.envs import robot, task
from twowheel.envs.cpu_batch import CpuBatch
from twowheel.train.controllers.export import export as write
from twowheel.train.controllers.lqr import LQR
from twowheel.train.laws import estimator, full_lqr, kalman
from twowheel.train.laws.estimator import FilteredLQR, StatefulController
from twowheel.train.laws.full_lqr import FullLQR
from twowheel.train.laws.kalman import ESTIMATE
from twowheel.train.laws.lqr import measured_state
from twowheel.train.runs import policy_file

MODEL = robot.load_model()
POLICY = FilteredLQR.build(MODEL, robot.CONTROL_DT)
LAWS = {"lqr-planar": POLICY, "lqr": FullLQR.build(MODEL, robot.CONTROL_DT)}
QUIET = {"randomize": False, "push_interval_s": 0.0}  # the suite's standing and tracking robot, noisy
COM = ESTIMATE.index("com_offset")
BIASES = [ESTIMATE.index("gyro_pitch_bias"), ESTIMATE.index("gyro_yaw_bias")]


def rollout(ctrl, steps: int, seed: int, cmd=(0.0, 0.0, 0.08), **overrides):
    """A C MuJoCo episode under `ctrl`: per step (obs, action, true pitch, true speed, legs, command)."""
    env = gymnasium.make("TwoWheel-Drive-v0", **overrides)
    inner = env.unwrapped
    batch, spec = inner._batch, inner.task_spec
    start = np.array([0.5, 0.5, 0.5, 0.3, 0.5, 0.5, 0.0])  # upright, at rest
    obs, _ = env.reset(seed=seed, options={"start": start, "command": np.asarray(cmd, float)})
    rows = []
    for _ in range(steps):
        action = ctrl(obs)
        qpos, qvel = batch.qpos[0], batch.qvel[0]
        reading = task.read(np, spec, qpos, qvel, batch.down[0])
        speed = spec.wheel_radius * (qvel[spec.layout.wheel_qvel].mean() + qvel[4])  # the model's v
        rows.append((obs, action, reading.pitch, speed, qpos[spec.layout.leg_qpos].mean(), batch.command[0]))
        obs, _, fell, _, _ = env.step(action)
        assert not fell
    return rows


@pytest.mark.parametrize("leg", list(POLICY.legs))
def test_estimator_is_observable_and_stable_at_every_scheduled_leg(leg):
    """The biases and the loads are observable from the 7 readings with the robot's states, and
    every error mode of the steady filter decays, at each leg of the schedule."""
    d = kalman.design_at(MODEL, leg, robot.CONTROL_DT, envs.default_config("balance"))
    assert d["ad"].shape == (len(ESTIMATE),) * 2
    assert np.linalg.matrix_rank(kalman.observability(d["ad"], d["c"])) == len(ESTIMATE)
    assert np.abs(kalman.estimator_poles(d["ad"], d["c"], d["gain"])).max() < 1
    # The shipped table's steady gain is the limit of the Kalman recursion itself (10,000 updates
    # from a unit covariance: the slowest error mode, 0.998, has decayed by 1e-8), not scipy's DARE.
    r = kalman.measurement_noise(envs.default_config("balance"))
    limit = kalman.kalman_sequence(d["ad"], d["c"], d["q"], r, np.eye(len(d["ad"])), 10_000)[0][-1]
    gains = estimator.table_parts(np, POLICY.table[list(POLICY.legs).index(leg)])["gains"]
    np.testing.assert_allclose(gains[kalman.STEADY - 1], limit, rtol=1e-6, atol=1e-9 * np.abs(limit).max())


def test_the_robot_holds_still_where_balance_says():
    """Under each load the model's accelerations vanish at the pitch and wheel torques of
    kalman.balance: a COM offset's torque leans the body, wheels free; a floor force leans it
    and brakes the wheels."""
    p = robot.params_at(MODEL, 0.08)
    mass = kalman.base_mass(MODEL)
    a, b = kalman.augmented_model(p, mass)
    for i, (pitch, left, right) in zip(range(COM, len(ESTIMATE)), kalman.balance(p, mass).T):
        x = np.zeros(len(ESTIMATE))
        x[1], x[i] = pitch, 1.0
        np.testing.assert_allclose(a @ x + b @ [left, right], 0.0, atol=1e-12)
    assert kalman.balance(p, mass)[1:, 0] == pytest.approx([0.0, 0.0])


def standing(law, com: float = 0.0, gyro_bias: float = 0.0, seconds: float = 8.0, seed: int = 0):
    """(base xy displacement [m], final filter state, body roll [T] [rad]) of a standing C MuJoCo
    episode under `law`, the base's COM `com` forward and `gyro_bias` [rad/s] added to all three
    gyro readings."""
    batch = CpuBatch(envs.resolve_config("balance", QUIET), 1)
    batch.rngs[0] = np.random.default_rng(seed)
    start = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])  # upright, at rest, facing +x
    obs = batch.reset([0], [{"start": start, "command": np.array([0.0, 0.0, 0.08])}])
    model, data = batch.models[0], batch.datas[0]
    base = model.body("base").id
    model.body_ipos[base, 0] += com
    model.body_sameframe[base] = 0  # else C MuJoCo keeps the body's COM at its frame
    mujoco.mj_forward(model, data)
    xy = data.qpos[:2].copy()
    gyro, state, roll = task.obs_slices()["gyro"], law.initial_state(np, (1,)), []
    for _ in range(round(seconds / robot.CONTROL_DT)):
        obs = obs.astype(np.float64)
        obs[:, gyro] += 0.25 * gyro_bias  # the observation's gyro scale
        action, state = law.step(np, obs, state)
        obs, _, fell, _ = batch.step(action)
        assert not fell.any()
        w, x, y, z = data.qpos[3:7]
        roll.append(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    return float(np.linalg.norm(data.qpos[:2] - xy)), state[0], np.array(roll)


@pytest.mark.parametrize("name", list(LAWS))
def test_a_com_offset_does_not_make_it_drift(name):
    """2 cm forward: the offset is learned and the body balanced over the axle near the place it
    started."""
    drift, state, _ = standing(LAWS[name], com=0.02)
    assert drift < 0.15, drift
    assert state[COM] == pytest.approx(0.02, rel=0.2)
    assert abs(state[COM + 1]) < 0.01  # level ground


@pytest.mark.parametrize("name", list(LAWS))
def test_a_gyro_bias_does_not_make_it_drift(name):
    """0.1 rad/s on every gyro axis, five times the design's floor: the biases are learned."""
    drift, state, roll = standing(LAWS[name], gyro_bias=0.1)
    assert drift < 0.15, drift
    np.testing.assert_allclose(state[BIASES], 0.1, atol=0.02)
    if name == "lqr":  # its roll filter's own bias: unlearned, the legs would level the body 2.7 deg off
        assert state[full_lqr.STATE_SIZE - 1] == pytest.approx(0.1, abs=0.01)
        assert np.rad2deg(np.abs(roll[len(roll) // 2 :])).mean() < 2.0


def test_a_restart_carries_the_biases_and_the_loads():
    """A gated restart takes the robot's states from the measurement (less the biases) and keeps
    the biases and loads as they were; within an episode's start it drops the loads to 0 and
    starts the start's steps again, START_AGAIN times at most, then goes on with the restart's
    gains."""
    obs = np.zeros((1, task.OBS_SIZE))
    obs[0, task.obs_slices()["gravity"]] = [0.0, 0.0, -1.0]
    obs[0, task.obs_slices()["gyro"]] = 0.25 * np.array([0.0, 3.0, 0.5])  # a large pitch rate
    learned, biases = [0.05, -0.03, 0.02, -0.1], [0.05, -0.03, 0.0, 0.0]
    start, most = kalman.STEADY + 3, kalman.START_AGAIN
    cases = (  # (starts again so far, count) -> (the same after, biases and loads)
        ((0, kalman.STEADY), (0, 1), learned),
        ((0, start), (1, kalman.STEADY + 1), biases),
        ((most, start), (most, 1), biases),
    )
    for before, after, kept in cases:
        state = np.zeros((1, estimator.STATE_SIZE))
        state[0, kalman.AUGMENTED], state[0, -2:] = learned, before
        _, nxt = POLICY.step(np, obs, state)
        np.testing.assert_array_equal(nxt[0, -2:], after)
        np.testing.assert_allclose(nxt[0, kalman.AUGMENTED], kept)
        assert nxt[0, 4] == pytest.approx(3.0 - 0.05, abs=1e-6)  # the pitch rate, its bias removed


def estimate_and_raw_errors(seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """RMS errors (pitch, speed) of the estimate and of the raw reading after the first second of a
    standing episode, and its mean leg extension [m]."""
    ctrl = StatefulController(POLICY)
    ctrl.reset(1)
    est, raw = [], []

    def act(obs):
        action = ctrl.act(obs[None])[0]
        est.append(ctrl.state[0, :6].copy())
        raw.append(
            measured_state(np, POLICY.lqr.raw(np, obs.astype(np.float64)), POLICY.lqr.schedule.wheel_radius)
        )
        return action

    rows = rollout(act, 500, seed=seed, **QUIET)
    truth = np.array([(r[2], r[3]) for r in rows])[50:]
    est, raw = np.array(est)[50:, [1, 3]], np.array(raw)[50:, [1, 3]]
    est_rms, raw_rms = (np.sqrt(np.mean((e - truth) ** 2, axis=0)) for e in (est, raw))
    return est_rms, raw_rms, float(np.mean([r[4] for r in rows]))


def test_estimate_beats_the_raw_reading_as_far_as_the_filter_can():
    """Pitch 3x better than the raw reading; speed at least 2x and within 15% of the steady filter's
    own ceiling at the episodes' leg (kalman.speed_ceiling, 2.7-3.0x over the legs: the
    unstable pole keeps any filter on these sensors from 3x), over seeds 0-7: one episode's speed
    ratio spreads 1.9-2.8x with its noise draw (measured: mean 2.37 against 2.71, 0.87)."""
    runs = [estimate_and_raw_errors(seed) for seed in range(8)]
    pitch, speed = (np.mean([raw[k] / est[k] for est, raw, _ in runs]) for k in (0, 1))
    leg = np.mean([leg for _, _, leg in runs])
    ceiling = kalman.speed_ceiling(MODEL, leg, robot.CONTROL_DT, envs.default_config("balance"))
    assert pitch >= 3, pitch
    assert speed >= 2 and speed >= 0.85 * ceiling, (speed, ceiling)


@pytest.mark.parametrize("height", [0.02, 0.08, 0.14])
def test_legs_hold_the_commanded_height_within_2_mm(height):
    ctrl = StatefulController(POLICY)
    ctrl.reset(1)
    rows = rollout(lambda obs: ctrl.act(obs[None])[0], 150, seed=1, cmd=np.array([0.0, 0.0, height]), **QUIET)
    legs = np.array([r[4] for r in rows])[100:]  # the last second
    assert abs(legs.mean() - height) < 0.002


def test_leg_feedforward_is_the_servos_static_sag():
    act = MODEL.actuator(robot.LEG_ACTUATORS[0]).id
    kp, base = MODEL.actuator_gainprm[act, 0], MODEL.body_mass[MODEL.body("base").id]
    assert POLICY.leg_offset * POLICY.lqr.leg_half == pytest.approx(base * 9.81 / 2 / kp, rel=1e-3)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    path = tmp_path_factory.mktemp("lqr") / "lqr.pt2"
    write(LQR(POLICY), path)
    return path, policy_file.load(path)


@pytest.fixture(scope="module")
def noisy_episode() -> tuple[np.ndarray, np.ndarray]:
    """(obs [T, OBS] float32, action [T, 4]) of a whole noisy episode under `lqr`."""
    ctrl = StatefulController(POLICY)
    ctrl.reset(1)
    rows = rollout(lambda obs: ctrl.act(obs[None])[0], 500, seed=2, **QUIET)
    return np.stack([r[0] for r in rows]).astype(np.float32), np.stack([r[1] for r in rows])


def test_exported_lqr_matches_over_a_whole_episode_in_a_torch_only_process(exported, noisy_episode, tmp_path):
    path, (_, meta) = exported
    assert meta["network"]["estimator"] is True and meta["state_size"] == estimator.STATE_SIZE
    obs, ref = noisy_episode
    assert np.ptp(ref[:, :2]) > 0.1  # the wheels did work
    commands = run_torch_only([path], obs[:, None], tmp_path)[str(path)][:, 0]  # state passed along
    actions = policy_file.commands_to_actions(meta, commands)
    np.testing.assert_allclose(actions, np.clip(ref, -1, 1), atol=1e-5)


def test_the_law_is_one_on_numpy_jax_and_torch_over_a_whole_episode(exported, noisy_episode):
    """FilteredLQR.step on numpy (float64), jitted jax and the exported torch program (float32),
    two episodes at once, action and filter state within 1e-5 at every step; zeros restart it."""
    module, meta = exported[1]
    obs = noisy_episode[0]
    batch = np.stack([obs, obs[::-1]], axis=1)  # [T, 2, OBS]: two episodes at once
    states, state_t = step_three_backends(POLICY, module, meta, batch)
    state_np = states[-1]
    with torch.no_grad():  # zeros start afresh: the first action again, not the carried-on one
        first, _ = module(torch.as_tensor(batch[0]), torch.zeros(2, meta["state_size"]))
        carried, _ = module(torch.as_tensor(batch[0]), state_t)
    a0, _ = POLICY.step(np, batch[0].astype(np.float64), POLICY.initial_state(np, (2,)))
    a_carried, _ = POLICY.step(np, batch[0].astype(np.float64), state_np)
    np.testing.assert_allclose(policy_file.commands_to_actions(meta, first.numpy()), a0, atol=1e-5)
    np.testing.assert_allclose(policy_file.commands_to_actions(meta, carried.numpy()), a_carried, atol=1e-5)
