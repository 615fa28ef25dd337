"""The Gymnasium twins on C MuJoCo: API checks, determinism, long random rollouts."""

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from twowheel import envs  # noqa: F401  (registers the envs)

IDS = ["TwoWheel-Balance-v0", "TwoWheel-Drive-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_passes_gymnasium_and_sb3_checkers_without_a_warning(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id):
    def episode(seed):
        env = gymnasium.make(env_id)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(100):
            obs, reward, *_ = env.step(env.action_space.sample())
            out.append(np.append(obs, reward))
        return out[0], np.array(out[1:])

    a, b, c = episode(3), episode(3), episode(4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[1], c[1])


@pytest.mark.parametrize("env_id", IDS)
def test_long_random_rollout_stays_finite(env_id):
    env = gymnasium.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    episodes = 0
    for _ in range(3000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(obs).all() and np.isfinite(reward) and not info["nonfinite"]
        assert set(k for k in info if k.startswith("reward/")) == {
            f"reward/{k}" for k in env.unwrapped.cfg.reward_scales
        }
        if terminated or truncated:
            episodes += 1
            env.reset()
    assert episodes > 5  # random actions fall: terminations happen and resets work


def test_renders_headless():
    env = gymnasium.make("TwoWheel-Balance-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.std() > 5  # a picture, not a blank


def test_a_renderer_left_open_is_released_at_exit_without_tracebacks():
    code = (
        "import gymnasium; from twowheel import envs\n"
        "env = gymnasium.make('TwoWheel-Balance-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
        "print(env.render().shape)\n"  # no env.close(): a user's script that just ends
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "(480, 640, 3)" in out.stdout, out.stderr[-2000:]
    assert "Exception ignored" not in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]
