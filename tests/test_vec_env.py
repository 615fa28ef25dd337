"""The SB3 VecEnv over the batch: DummyVecEnv's semantics (auto-reset, terminal_observation, time limit)."""

import gymnasium
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from twowheel import envs
from twowheel.envs import task
from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.train.agents.vec_env import BatchVecEnv

N = 3
SHORT = {"episode_s": 0.4, "push_interval_s": 0.2}  # 20-step episodes, pushes within them


def _dummy(cfg: dict) -> DummyVecEnv:
    """The reference: SB3's DummyVecEnv over time-limited N = 1 envs."""
    full = envs.resolve_config("balance", cfg)
    steps = round(full.episode_s / full.ctrl_dt)
    return DummyVecEnv(
        [lambda: gymnasium.wrappers.TimeLimit(TwoWheelGymEnv("balance", **cfg), steps) for _ in range(N)]
    )


def test_steps_as_dummy_vec_env_over_gym_envs():
    """Same seed, same actions: the same observations, rewards, dones and infos, resets included."""
    ours, ref = BatchVecEnv(envs.resolve_config("balance", SHORT), N), _dummy(SHORT)
    ours.seed(5)
    ref.seed(5)
    np.testing.assert_allclose(ours.reset(), ref.reset(), atol=1e-6)
    for info, info_r in zip(ours.reset_infos, ref.reset_infos):
        np.testing.assert_array_equal(info["command"], info_r["command"])
    actions = np.random.default_rng(0).uniform(-0.6, 0.6, (80, N, 4)).astype(np.float32)
    kinds = set()
    for t in range(80):
        obs, rewards, dones, infos = ours.step(actions[t])
        obs_r, rewards_r, dones_r, infos_r = ref.step(actions[t])
        np.testing.assert_allclose(obs, obs_r, atol=1e-6, err_msg=f"step {t}")
        np.testing.assert_allclose(rewards, rewards_r, rtol=1e-6)
        assert dones.tolist() == dones_r.tolist() and rewards.dtype == rewards_r.dtype == np.float32
        for info, info_r in zip(infos, infos_r):
            assert set(info) == set(info_r)
            assert info["TimeLimit.truncated"] == info_r["TimeLimit.truncated"]
            if "terminal_observation" in info:
                last, last_r = info["terminal_observation"], info_r["terminal_observation"]
                np.testing.assert_allclose(last, last_r, atol=1e-6)
                kinds.add("truncated" if info["TimeLimit.truncated"] else "fell")
    assert kinds == {"truncated", "fell"}  # both ways an episode ends were exercised


def test_auto_reset_keeps_the_terminal_observation():
    venv = BatchVecEnv(envs.default_config("balance"), N)
    venv.seed(0)
    obs = venv.reset()
    actions = np.tile([1.0, 1.0, 0.0, 0.0], (N, 1)).astype(np.float32)  # full torque: it falls
    for _ in range(200):
        new, _, dones, infos = venv.step(actions)
        if dones.any():
            break
        obs = new
    i = int(np.flatnonzero(dones)[0])
    last = infos[i]["terminal_observation"]
    assert last.shape == (task.OBS_SIZE,) and not infos[i]["TimeLimit.truncated"]
    assert abs(np.arcsin(last[0])) > abs(np.arcsin(obs[i, 0]))  # it leant further before the end
    assert not np.allclose(new[i], last)  # the returned observation is the next episode's first
    assert venv.batch.pos_ref[i] == 0.0 and venv.batch.datas[i].time == 0.0
    assert venv._steps[i] == 0


def test_truncation_at_the_episode_length():
    venv = BatchVecEnv(
        envs.resolve_config("balance", {"episode_s": 0.1, "init_pitch_deg": 0.0, "push_interval_s": 0.0}), N
    )
    venv.seed(1)
    venv.reset()
    for t in range(1, 6):  # 5 steps of 20 ms, nobody falls from upright that fast
        _, _, dones, infos = venv.step(np.zeros((N, 4), np.float32))
        assert dones.tolist() == [t == 5] * N
    assert all(info["TimeLimit.truncated"] and "terminal_observation" in info for info in infos)


def test_seeds_attributes_and_methods():
    a, b = BatchVecEnv(envs.default_config("drive"), N), BatchVecEnv(envs.default_config("drive"), N)
    a.seed(3)
    b.seed(3)
    np.testing.assert_array_equal(a.reset(), b.reset())
    b.seed(4)
    assert not np.array_equal(a.reset(), b.reset())
    assert a.get_attr("render_mode") == [None] * N and a.env_is_wrapped(gymnasium.Wrapper) == [False] * N
    np.testing.assert_array_equal(a.get_attr("command", [1])[0], a.batch.command[1])
    a.set_attr("command", np.array([0.5, 0.0, 0.1]), [2])
    assert a.batch.command[2].tolist() == [0.5, 0.0, 0.1] and a.batch.command[0].tolist() != [0.5, 0.0, 0.1]
    assert a.has_attr("models") and not a.has_attr("no_such_attribute")
    with pytest.raises(NotImplementedError):
        a.set_attr("max_steps", 3)
    with pytest.raises(NotImplementedError):
        a.env_method("reset")
