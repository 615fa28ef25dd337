"""Brax-PPO backend on a tiny MJX pendulum: train, checkpoints, resume, inference, numpy export, shims."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import os
import subprocess
import sys
import textwrap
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
    assert [p["step"] for p in progress] == [0, HALF, ALL]
    last = progress[-1]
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
    # two epochs, one compile of the epoch: the pmap matches the state's placement (jax_compat.matching_pmap)
    assert len([n for n in compiled if "training_epoch" in n or n.endswith("(_fun)")]) == 1, compiled
    last = reports[-1]
    # every env finishes a 4-step episode every 4 steps: brax's logger has seen them all
    assert last["eval/episode_length"] == pytest.approx(4.0)
    terms = last["eval/episode_reward/upright"] + last["eval/episode_reward/effort"]
    assert last["eval/episode_reward"] == pytest.approx(terms, rel=1e-5)
    assert 0 < last["eval/episode_reward/upright"] <= 4.0
    assert 0 < result.train_jit_s <= result.compile_s and last["train_jit_s"] == result.train_jit_s


def test_training_episodes_keep_brax_loggers_means_under_the_evaluators_keys():
    episodes = brax_progress.TrainingEpisodes()
    assert episodes.take() == {} and episodes.mean_reward() is None
    episodes.update(64, {"episode/sps": 1e4})  # brax's logger before any episode finished
    assert episodes.take() == {}
    logged = {"episode/sps": 1e4, "episode/sum_reward": 8.0, "episode/length": 400.0}
    logged["episode/reward/alive"] = 7
    episodes.update(128, logged)
    assert episodes.mean_reward() == 8.0
    assert episodes.take() == {
        "eval/episode_reward": 8.0,
        "eval/episode_length": 400.0,
        "eval/episode_reward/alive": 7.0,
    }


def test_training_episodes_beat_with_the_env_steps_when_due():
    beats: list[int] = []
    episodes = brax_progress.TrainingEpisodes(heartbeat=beats.append, beat_s=0.0)
    episodes.update(20, {"episode/sps": 1.0})
    episodes.update(40, {"episode/sps": 1.0})
    assert beats == [20, 40]
    slow = brax_progress.TrainingEpisodes(heartbeat=beats.append, beat_s=3600.0)
    slow.update(60, {"episode/sps": 1.0})
    assert beats == [20, 40]  # not due yet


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
    assert done.step == ALL and ckpts == [ALL] and len(progress) == 2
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


def _python(code: str, **env: str) -> str:
    """Run code in a fresh interpreter (XLA flags and jax patches must precede `import jax`)."""
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={
            **os.environ,
            "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            **env,
        },
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_device_put_replicated_shim_matches_jax() -> None:
    out = _python(
        """
        import warnings
        import jax, jax.numpy as jnp
        from twowheel.train.agents import jax_compat
        devs = jax.local_devices()
        tree = {"a": jnp.arange(6.0).reshape(2, 3), "b": jnp.int32(7), "c": 1.5}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            native = getattr(jax, "device_put_replicated", None)  # gone in jax >= 0.10
        want = native(tree, devs) if native else jax.tree.map(lambda x: jnp.stack([x] * len(devs)), tree)
        pmapped = jax.pmap(lambda t: t, axis_name="i")(want)
        orig = jax.__getattr__
        def removed(name):  # what jax >= 0.10 does: its deprecation table raises AttributeError
            if name in ("device_put_replicated", "device_put_sharded"):
                raise AttributeError(name)
            return orig(name)
        jax.__getattr__ = removed  # delattr won't do: jax 0.9 serves these from __getattr__
        assert not hasattr(jax, "device_put_replicated")
        with jax_compat.patched() as names:
            assert names == ["device_put_replicated", "device_put_sharded"]
            with jax_compat.patched() as again:
                assert again == []  # present now: nothing to set
            got = jax.device_put_replicated(tree, devs)
            sh = jax.device_put_sharded([tree] * len(devs), devs)
        assert not hasattr(jax, "device_put_replicated")  # put back as it was: absent
        assert not hasattr(jax, "device_put_sharded")
        for k in tree:
            g, w, p = got[k], want[k], pmapped[k]
            assert g.shape == w.shape == (len(devs),) + jnp.shape(tree[k]), k
            assert g.dtype == w.dtype and not g.weak_type, k
            assert (g == w).all(), k
            assert g.sharding == p.sharding, (g.sharding, p.sharding)  # laid out as pmap returns
        assert sh["a"].sharding == pmapped["a"].sharding and (sh["a"] == want["a"]).all()
        print("ok", len(devs), bool(native))
    """,
        XLA_FLAGS="--xla_force_host_platform_device_count=2",
        JAX_PLATFORMS="cpu",
    )
    assert out.split()[:2] == ["ok", "2"]


@pytest.mark.slow
@pytest.mark.skipif(
    tuple(int(v) for v in jax.__version__.split(".")[:2]) >= (0, 10),
    reason="jaxlib 0.11.2's XLA:CPU segfaults compiling pmap(vmap(mjx.forward)) on forced host devices",
)
def test_train_on_two_host_devices() -> None:
    out = _python(
        """
        import jax
        from tests.pendulum import HP, EPISODE, Pendulum
        from twowheel.train.agents import brax_ppo
        import dataclasses
        assert jax.local_device_count() == 2
        hp = dataclasses.replace(HP, num_timesteps=64, num_evals=1, run_evals=False)
        r = brax_ppo.train(Pendulum(), hp, seed=1, episode_length=EPISODE, checkpoint_cb=None,
                           progress_cb=None)
        print("step", r.step)
    """,
        XLA_FLAGS="--xla_force_host_platform_device_count=2",
        JAX_PLATFORMS="cpu",
    )
    assert "step 64" in out
