"""Brax-PPO backend on a tiny MJX pendulum: train, checkpoints, resume, inference, numpy export, progress."""

from __future__ import annotations

import dataclasses
import importlib.metadata
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import State, Wrapper
from pendulum import EPISODE, HP, LEARNING, LEARNING_EPISODE, Pendulum

from twowheel.train.agents import brax_ppo, brax_progress

ROOT = Path(__file__).resolve().parents[1]

# conftest.py's pendulum_run: LEARNING's two epochs of 20,480 env steps, evals on (the learning run).
HALF, ALL = 20_480, 40_960


@pytest.mark.slow
def test_train_reports_and_checkpoints(pendulum_run: dict) -> None:
    result, ckpts, progress = pendulum_run["result"], pendulum_run["ckpts"], pendulum_run["progress"]
    assert result.step >= LEARNING.num_timesteps == ALL
    assert [s for s, _ in ckpts] == [HALF, ALL]
    leaves = jax.tree.leaves(ckpts[-1][1])
    assert leaves and all(isinstance(x, np.ndarray) for x in leaves)
    reports = [p for p in progress if not p.get("heartbeat")]  # a slow machine adds 20 s heartbeats
    assert [p["step"] for p in reports] == [0, HALF, ALL]
    last = reports[-1]
    for key in (
        "wall_s",
        "compile_s",
        "train_s",
        "steps_per_s",
        "eta_s",
        "eval/episode_reward",
        "eval/episode_reward/upright",
        "eval/episode_reward/effort",
    ):
        assert key in last, key
    assert last["steps_per_s"] > 0 and last["compile_s"] > 0 and last["eta_s"] == 0
    assert np.isfinite(last["eval/episode_reward"])
    print(
        f"\ncompile_s={result.compile_s:.1f} train_s={result.train_s:.2f} wall_s={result.wall_s:.1f} "
        f"steps_per_s={last['steps_per_s']:.0f}"
    )


@pytest.mark.slow
def test_progress_from_training_rollouts_without_evals() -> None:
    """run_evals off: no evaluator unroll compiles, and progress is the training episodes' means."""
    progress: list[dict] = []
    compiled: list[str] = []

    def listen(event: str, duration: float, fun_name: str = "", **_) -> None:
        if event.endswith("backend_compile_duration"):
            compiled.append(fun_name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        hp = dataclasses.replace(HP, run_evals=False)
        result = brax_ppo.train(
            Pendulum(), hp, seed=0, episode_length=4, checkpoint_cb=None, progress_cb=progress.append
        )
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert result.step >= HP.num_timesteps
    reports = [p for p in progress if not p.get("heartbeat")]  # a slow machine adds 20 s heartbeats
    assert [p["step"] for p in reports] == [64, 128]  # no eval at step 0
    assert not any("eval" in name for name in compiled), compiled
    # two epochs of two training steps each: one compile of the step
    assert [n for n in compiled if "training_step" in n] == ["jit(_training_step)"], compiled
    last = reports[-1]
    # every env finishes a 4-step episode every 4 steps: the epoch's totals hold them all
    assert last["eval/episode_length"] == pytest.approx(4.0)
    terms = last["eval/episode_reward/upright"] + last["eval/episode_reward/effort"]
    assert last["eval/episode_reward"] == pytest.approx(terms, rel=1e-5)
    assert 0 < last["eval/episode_reward/upright"] <= 4.0
    assert 0 < result.train_jit_s <= result.compile_s and last["train_jit_s"] == result.train_jit_s


def test_progress_gives_the_training_episodes_means_under_the_evaluators_keys():
    progress = brax_progress.Progress(t0=0.0, step0=0, planned=128, send=None)
    assert progress.episode_means({"episodes": 0.0, "episode/sum_reward": 0.0}) == {}
    totals = {
        "episodes": 2.0,
        "episode/sum_reward": 16.0,
        "episode/length": 800.0,
        "episode/reward/alive": 14.0,
    }
    assert progress.episode_means(totals) == {
        "eval/episode_reward": 8.0,
        "eval/episode_length": 400.0,
        "eval/episode_reward/alive": 7.0,
    }
    # an epoch in which no episode finished keeps the last means
    assert progress.episode_means({**totals, "episodes": 0.0})["eval/episode_reward"] == 8.0


def test_progress_heartbeat_counts_the_epochs_booked_and_the_steps_inside_one(monkeypatch):
    sent: list[dict] = []
    progress = brax_progress.Progress(t0=0.0, step0=1000, planned=1400, send=sent.append)
    monkeypatch.setattr(brax_progress, "HEARTBEAT_S", 3600.0)
    assert not progress.beat_due()
    monkeypatch.setattr(brax_progress, "HEARTBEAT_S", 0.0)
    assert progress.beat_due()
    progress.epoch_done(200, seconds=0.0)
    progress.heartbeat(50, {"episodes": 1.0, "episode/sum_reward": 3.0})
    beat = sent[-1]
    assert beat["heartbeat"] and beat["step"] == 1250 and beat["total_steps"] == 1400
    assert beat["eval/episode_reward"] == 3.0


def test_brax_is_the_version_these_notes_describe():
    """docs/brax.md: where brax 0.14.2 lacks a hook, read in its code; a new brax is to be read again."""
    assert importlib.metadata.version("brax") == "0.14.2"


@pytest.mark.slow
def test_resume_continues_step_count(pendulum_run: dict) -> None:
    step, params = pendulum_run["ckpts"][0]
    ckpts: list[int] = []
    progress: list[dict] = []
    result = brax_ppo.train(
        Pendulum(),
        LEARNING,
        seed=0,
        episode_length=LEARNING_EPISODE,
        restore={"step": step, "params": params},
        checkpoint_cb=lambda s, _: ckpts.append(s),
        progress_cb=progress.append,
    )
    assert ckpts == [ALL] and result.step == ALL
    progress = [p for p in progress if not p.get("heartbeat")]
    assert [p["step"] for p in progress] == [HALF, ALL]
    # the resumed run starts from the saved normalizer, not a fresh one
    assert int(result.params["normalizer"]["count"]) > int(params["normalizer"]["count"])
    # resuming a finished run trains nothing and hands the params back
    done = brax_ppo.train(
        Pendulum(),
        LEARNING,
        seed=0,
        episode_length=LEARNING_EPISODE,
        restore={"step": ALL, "params": result.params},
        checkpoint_cb=lambda s, _: ckpts.append(s),
        progress_cb=progress.append,
    )
    assert done.step == ALL and ckpts == [ALL] and len(progress) == 2  # it reported nothing
    np.testing.assert_array_equal(done.params["normalizer"]["mean"], result.params["normalizer"]["mean"])


@pytest.mark.slow
def test_inference_matches_brax(pendulum_run: dict) -> None:
    result = pendulum_run["result"]
    obs = np.random.default_rng(0).normal(size=(16, 3)).astype(np.float32) * 2.0
    act = brax_ppo.make_inference_fn(3, 1, LEARNING, result.params)
    ours = np.asarray(act(jnp.asarray(obs)))
    brax_policy = result.make_policy(brax_ppo.params_to_brax(result.params), deterministic=True)
    theirs = np.asarray(brax_policy(jnp.asarray(obs), jax.random.PRNGKey(0))[0])
    assert ours.shape == (16, 1)
    np.testing.assert_allclose(ours, theirs, atol=1e-6)


class RedrawnPendulum(Pendulum):
    """The pendulum with its rng in state.info, as the twowheel envs: wrappers.wrap_for_training's reset."""

    def reset(self, rng: jax.Array) -> State:
        state = super().reset(rng)
        return state.replace(info={**state.info, "rng": rng})


class PrivilegedOverHistory(Wrapper):
    """Dict observations over a frame history, as envs.wrappers.PrivilegedObs over ObsHistory: the
    policy's 'state' (the stacked frames) and a critic's 'privileged_state' (qpos, qvel)."""

    @property
    def observation_size(self) -> dict[str, tuple[int]]:
        return {"state": (self.env.observation_size,), "privileged_state": (2,)}

    def reset(self, rng: jax.Array) -> State:
        return self._with_privileged(self.env.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        return self._with_privileged(self.env.step(state.replace(obs=state.obs["state"]), action))

    def _with_privileged(self, state: State) -> State:
        d = state.pipeline_state
        return state.replace(obs={"state": state.obs, "privileged_state": jnp.concatenate([d.qpos, d.qvel])})


@pytest.mark.slow
def test_privileged_critic_over_a_history_trains_resumes_and_acts_on_the_frames_alone() -> None:
    from twowheel.envs.wrappers import ObsHistory, wrap_for_training

    # no evaluator to compile: evals are test_train_reports_and_checkpoints' concern
    hp = dataclasses.replace(HP, privileged_critic=True, obs_history=3, num_evals=2, run_evals=False)
    env = PrivilegedOverHistory(ObsHistory(RedrawnPendulum(), 3))
    ckpts: list[tuple[int, dict]] = []
    first = brax_ppo.train(
        env, hp, seed=0, episode_length=EPISODE, wrap_env_fn=wrap_for_training,
        checkpoint_cb=lambda step, p: ckpts.append((step, p)), progress_cb=None,
    )  # fmt: skip
    params = first.params
    assert params["normalizer"]["mean"].shape == (9,)  # 3 frames of 3
    assert params["policy"]["params"]["hidden_0"]["kernel"].shape[0] == 9
    assert params["value_normalizer"]["mean"].shape == (2,)  # the critic reads qpos, qvel
    assert params["value"]["params"]["hidden_0"]["kernel"].shape[0] == 2
    obs = np.random.default_rng(0).normal(size=(16, 9)).astype(np.float32)
    ours = np.asarray(brax_ppo.make_inference_fn(9, 1, hp, params)(jnp.asarray(obs)))
    policy = first.make_policy(brax_ppo.params_to_brax(params), deterministic=True)
    both = {"state": jnp.asarray(obs), "privileged_state": jnp.zeros((16, 2))}
    np.testing.assert_allclose(ours, np.asarray(policy(both, jax.random.PRNGKey(0))[0]), atol=1e-6)
    resumed = brax_ppo.train(
        env, dataclasses.replace(hp, num_timesteps=256), seed=0, episode_length=EPISODE,
        wrap_env_fn=wrap_for_training, restore={"step": ckpts[-1][0], "params": ckpts[-1][1]},
        checkpoint_cb=None, progress_cb=None,
    )  # fmt: skip
    assert resumed.step > ckpts[-1][0]
    assert int(resumed.params["normalizer"]["count"]) > int(params["normalizer"]["count"])
    assert int(resumed.params["value_normalizer"]["count"]) > int(params["value_normalizer"]["count"])
