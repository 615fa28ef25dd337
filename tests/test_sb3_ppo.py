"""SB3-PPO backend on the real balance env (C MuJoCo): train, checkpoints, resume, numpy policy, learning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from twowheel import envs
from twowheel.train.agents import sb3_ppo
from twowheel.train.config import SB3PPO

TINY = SB3PPO(
    total_timesteps=1024,
    n_envs=2,
    n_steps=64,  # a rollout is 128 env steps
    batch_size=64,
    n_epochs=2,
    log_every=256,
    net_arch=(16, 16),
)
KEYS = {"step", "wall_s", "compile_s", "train_s", "steps_per_s", "eta_s", "eval/episodes"}


def _train(hp, restore=None, checkpoint_every=512, seed=0):
    ckpts, progress = [], []
    result = sb3_ppo.train(
        envs.default_config("balance"),
        hp,
        seed=seed,
        checkpoint_every=checkpoint_every,
        checkpoint_cb=lambda step, payload: ckpts.append((step, payload)),
        progress_cb=progress.append,
        restore=restore,
    )
    return result, ckpts, progress


@pytest.fixture(scope="module")
def tiny_run():
    return _train(TINY)


def test_tiny_train_finishes_with_progress_and_checkpoints(tiny_run):
    result, ckpts, progress = tiny_run
    assert result.step == 1024 and result.model.num_timesteps == 1024
    assert result.compile_s == 0.0 and result.train_s > 0 and result.wall_s >= result.train_s
    # every log_every steps (up to one vec step late), the last at the end
    steps = [p["step"] for p in progress]
    assert steps == [256, 512, 768, 1024]
    for p in progress:
        assert KEYS <= set(p), set(p)
        assert p["compile_s"] == 0.0 and p["steps_per_s"] > 0
    last = progress[-1]
    assert result.metrics == last and last["eta_s"] == 0
    # episodes of a barely trained policy are short: each window has some
    assert all(p["eval/episodes"] > 0 for p in progress)
    assert {"eval/episode_reward", "eval/episode_length", "eval/episode_reward/alive"} <= set(last)
    terms = sum(v for k, v in last.items() if k.startswith("eval/episode_reward/"))
    assert terms == pytest.approx(last["eval/episode_reward"], abs=1e-3)  # reward = sum of terms
    assert last["eval/episode_reward/alive"] == pytest.approx(last["eval/episode_length"])  # 1 a step
    assert any(k.startswith("training/") for k in last)  # losses of the last PPO update
    # checkpoints at rollout boundaries past each multiple of checkpoint_every, and at the end
    assert [s for s, _ in ckpts] == [512, 1024]
    assert ckpts[-1][1] == result.payload
    for step, payload in ckpts:
        assert isinstance(payload, bytes)
        assert sb3_ppo.load_policy(payload).num_timesteps == step


def test_resume_continues_the_step_count(tiny_run):
    _, ckpts, _ = tiny_run
    step0, payload = ckpts[0]
    hp = dataclasses.replace(TINY, total_timesteps=1536)
    result, new_ckpts, progress = _train(hp, restore=payload)
    assert result.step == 1536
    assert [p["step"] for p in progress] == [768, 1024, 1280, 1536]
    assert [s for s, _ in new_ckpts] == [1024, 1536]
    assert sb3_ppo.load_policy(result.payload).num_timesteps == 1536
    # steps_per_s counts this call's steps only
    assert progress[-1]["steps_per_s"] == pytest.approx((1536 - step0) / progress[-1]["train_s"])
    # the restored params are where training started: the resumed model moved away from them
    before = sb3_ppo.load_policy(payload).policy.state_dict()
    after = result.model.policy.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)


def test_resume_with_nothing_left_returns_the_checkpoint(tiny_run):
    result0, _, _ = tiny_run
    result, ckpts, progress = _train(TINY, restore=result0.payload)
    assert result.step == 1024 and result.payload == result0.payload
    assert ckpts == [] and progress == []


def test_torch_form_matches_predict(tiny_run):
    from twowheel.train.controllers.sb3_policy import SB3Policy

    result, _, _ = tiny_run
    model = sb3_ppo.load_policy(result.payload)
    rng = np.random.default_rng(0)
    obs = rng.normal(0, 2, (1000, model.observation_space.shape[0])).astype(np.float32)
    ctrl = SB3Policy("tiny", model, envs.default_config("balance"), SB3PPO())
    assert ctrl.describe()["network"] == {"hidden": [16, 16], "activation": ["Tanh"]}
    want = sb3_ppo.deterministic_action(model, obs)
    one = sb3_ppo.deterministic_action(model, obs[0])
    assert one.shape == want.shape[1:]
    np.testing.assert_allclose(one, want[0], atol=1e-6)
    with torch.no_grad():
        np.testing.assert_allclose(ctrl.to_torch()(torch.from_numpy(obs)).numpy(), want, atol=1e-5, rtol=0)
        model.policy.action_net.weight.mul_(300.0)  # so that predict's clip to [-1, 1] is exercised too
    want = sb3_ppo.deterministic_action(model, obs)
    assert (np.abs(want) == 1.0).mean() > 0.3
    with torch.no_grad():
        np.testing.assert_allclose(ctrl.to_torch()(torch.from_numpy(obs)).numpy(), want, atol=1e-5, rtol=0)


def test_bad_arguments_fail_before_training():
    with pytest.raises(ValueError, match="checkpoint_every must be positive"):
        sb3_ppo.train(
            envs.default_config("balance"),
            TINY,
            seed=0,
            checkpoint_every=0,
            checkpoint_cb=None,
            progress_cb=None,
        )


def _random_policy_reward(episodes: int = 64) -> tuple[float, float]:
    """Mean episode reward and length of uniform random actions on the same env."""
    venv = sb3_ppo.make_vec_env(envs.default_config("balance"), 4)
    venv.seed(123)
    venv.reset()
    rng = np.random.default_rng(0)
    rewards, lengths = [], []
    while len(rewards) < episodes:
        _, _, dones, infos = venv.step(rng.uniform(-1, 1, (4, venv.action_space.shape[0])).astype(np.float32))
        for done, info in zip(dones, infos, strict=True):
            if done:
                rewards.append(info["episode"]["r"])
                lengths.append(info["episode"]["l"])
    venv.close()
    return float(np.mean(rewards)), float(np.mean(lengths))


def test_a_short_run_beats_a_random_policy():
    """~49k env steps (25-70 s on the 2-core box): episodes get longer and better than random ones.

    Measured (seed 0, balance, 2026-12-24): random actions -11.5 reward over 10.5 steps (the
    flailing wheels slip), this run +5.3 over 15.1 steps at 49k: 16.8 above random and 1.44x as
    long; the bars 12 and 1.3x."""
    random_reward, random_length = _random_policy_reward()
    hp = SB3PPO(total_timesteps=49152, n_envs=4, n_steps=256, batch_size=256, n_epochs=10, log_every=4096)
    _, _, progress = _train(hp, checkpoint_every=10**9)
    last = progress[-1]
    assert last["eval/episode_reward"] > random_reward + 12.0, (last, random_reward)
    assert last["eval/episode_length"] > 1.3 * random_length, (last, random_length)
