"""The C MuJoCo batch: N envs in one batch are N separate envs, and a subset reset touches only its envs."""

import numpy as np
import pytest

from twowheel import envs
from twowheel.envs import randomize, task
from twowheel.envs.cpu_batch import CpuBatch
from twowheel.envs.gym_env import TwoWheelGymEnv

# Every per-env feature on and frequent: randomized models, latency, noise, pushes, command resamples.
BUSY = {"push_interval_s": 0.3, "command_resample_s": 0.4}
N = 4


def _options(i: int) -> dict | None:
    """Envs 0 and 2 draw their episodes, 1 and 3 get fixed ones (as an eval gives)."""
    if i % 2 == 0:
        return None
    rng = np.random.default_rng(100 + i)
    start, model_u = rng.uniform(size=task.RESET_UNIFORMS), rng.uniform(size=randomize.UNIFORMS)
    return {"start": start, "model": model_u, "command": np.array([0.3, 0.2, 0.1])}


@pytest.mark.parametrize("task_name", ["balance", "drive"])
def test_a_batch_steps_as_separate_envs_do(task_name):
    """Same seeds, options and actions: every env of the batch follows its own N = 1 env exactly."""
    batch = CpuBatch(envs.resolve_config(task_name, BUSY), N)
    batch.rngs = [np.random.default_rng(i) for i in range(N)]
    singles = [TwoWheelGymEnv(task_name, **BUSY) for _ in range(N)]
    obs = batch.reset(range(N), [_options(i) for i in range(N)])
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=i, options=_options(i))[0])
    actions = np.random.default_rng(7).uniform(-1, 1, (150, N, 4))
    dones = 0
    for t in range(150):
        obs, reward, done, info = batch.step(actions[t] * 0.5)
        for i, env in enumerate(singles):
            o, r, d, _, single = env.step(actions[t, i] * 0.5)
            # numpy's vectorized transcendentals may round the last bit differently at other lengths
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-6, err_msg=f"env {i} step {t}")
            np.testing.assert_allclose(batch.datas[i].qpos, env.data.qpos, rtol=0, atol=1e-9)
            assert done[i] == d
            for key, value in single.items():
                np.testing.assert_allclose(info[key][i], value, rtol=1e-9, atol=1e-12, err_msg=key)
            assert reward[i] == pytest.approx(r, rel=1e-9, abs=1e-12)
            if d:
                np.testing.assert_allclose(batch.reset([i])[0], env.reset()[0], rtol=0, atol=1e-6)
        dones += int(done.sum())
    assert dones > 0  # the test went through resets too
    assert len({float(x) for x in batch.qpos[:, 0]}) == N  # the envs differ: none shadows another


def test_resetting_some_envs_leaves_the_others_alone():
    batch = CpuBatch(envs.resolve_config("drive", BUSY), 3)
    batch.rngs = [np.random.default_rng(i) for i in range(3)]
    batch.reset(range(3))
    for _ in range(10):
        batch.step(np.zeros((3, 4)))
    keep = [0, 2]
    names = ("qpos", "qvel", "command", "last_action", "ctrl_queue", "obs_offset", "down")
    before = {name: np.array(getattr(batch, name)[keep]) for name in names}
    refs = batch.pos_ref[keep].copy(), batch.yaw_ref[keep].copy()
    masses = [batch.models[i].body_mass.copy() for i in keep]
    datas = [(batch.datas[i].qpos.copy(), batch.datas[i].time) for i in keep]
    options = {"start": np.full(task.RESET_UNIFORMS, 0.5), "model": np.full(randomize.UNIFORMS, 0.5)}
    obs = batch.reset([1], [options])
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(batch, name)[keep], value, err_msg=name)
    np.testing.assert_array_equal(batch.pos_ref[keep], refs[0])
    np.testing.assert_array_equal(batch.yaw_ref[keep], refs[1])
    for i, mass, (qpos, time) in zip(keep, masses, datas):
        np.testing.assert_array_equal(batch.models[i].body_mass, mass)
        np.testing.assert_array_equal(batch.datas[i].qpos, qpos)
        assert batch.datas[i].time == time > 0
    # env 1 is at the start the options fix, as a fresh env would be
    assert batch.datas[1].time == 0.0 and batch.pos_ref[1] == 0.0
    fresh = TwoWheelGymEnv("drive", **BUSY)
    fresh.reset(seed=0, options=options)
    np.testing.assert_array_equal(batch.datas[1].qpos, fresh.data.qpos)
    np.testing.assert_array_equal(batch.models[1].body_mass, fresh.model.body_mass)
    assert obs.shape == (1, task.OBS_SIZE)
