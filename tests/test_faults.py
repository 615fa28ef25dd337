"""Faults during training: blown-up physics, diverged parameters, kill -9 at any moment."""

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import torch
from tiny import SB3_STEPPING

from twowheel.envs.gym_env import TwoWheelGymEnv
from twowheel.train import cli
from twowheel.train.agents import sb3_ppo
from twowheel.train.runs.metrics import read_metrics
from twowheel.train.runs.run_dir import RunDir

ROOT = Path(__file__).resolve().parents[1]
SB3 = ["configs/balance_sb3.yaml", *SB3_STEPPING, "checkpoint_every=128"]


def test_nonfinite_physics_resets_those_envs_and_is_counted(training):
    env, reset, step = training  # conftest.py: the training stack, shared with test_wrappers
    state = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    data = state.pipeline_state
    state = state.replace(pipeline_state=data.replace(qvel=data.qvel.at[1, 0].set(jnp.nan)))  # env 1 blows up
    state = step(state, jnp.zeros((2, env.action_size)))
    assert state.metrics["nonfinite"].tolist() == [0.0, 1.0]
    assert state.done.tolist() == [0.0, 1.0]
    assert np.isfinite(np.asarray(state.pipeline_state.qvel)).all()  # env 1 was redrawn
    assert all(np.isfinite(np.asarray(o)).all() for o in state.obs.values())
    assert np.isfinite(np.asarray(state.reward)).all()


def test_nonfinite_physics_ends_the_gym_episode():
    env = TwoWheelGymEnv("balance")
    env.reset(seed=0)
    env.data.qvel[0] = np.inf
    obs, reward, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["nonfinite"] and np.isfinite(obs).all() and np.isfinite(reward)


def test_nan_parameters_stop_the_run_and_keep_the_last_good_checkpoint(tmp_path, monkeypatch, capsys):
    checkpoint, calls = sb3_ppo._Run.checkpoint, []

    def poisoned(self, model):  # the second checkpoint finds NaN weights, as a diverged update leaves
        calls.append(model.num_timesteps)
        if len(calls) == 2:
            with torch.no_grad():
                next(model.policy.parameters()).fill_(float("nan"))
        return checkpoint(self, model)

    monkeypatch.setattr(sb3_ppo._Run, "checkpoint", poisoned)
    run = tmp_path / "run"
    code = cli.main(["train", *SB3, "train.total_timesteps=2048", "--run-dir", str(run)])
    out = capsys.readouterr().out
    assert code == 1
    assert "non-finite parameter values" in out and "last good checkpoint" in out
    steps = [c.step for c in RunDir.open(run).checkpoints()]
    assert steps == [calls[0]]  # the NaN one never landed
    assert not (run / "policy.pt2").exists()
    _, payload = RunDir.open(run).load_checkpoint()
    model = sb3_ppo.load_policy(payload)
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())


def test_nan_parameters_stop_a_brax_run_too(poisoned_brax_run):
    code, out, run = poisoned_brax_run  # conftest.py: tiny.BRAX, its second checkpoint's weights NaN
    assert code == 1 and "non-finite parameter values" in out
    assert len(RunDir.open(run).checkpoints()) == 1 and not (run / "policy.pt2").exists()


def test_kill9_at_any_moment_then_resume_continues(tmp_path):
    """SIGKILL lands at a random moment after the first checkpoint (mid-write included)."""
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "twowheel", "train", *SB3, "--run-dir", str(run)]
    proc = subprocess.Popen([*cmd, "train.total_timesteps=1000000"], cwd=ROOT, stdout=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not ((run / "config.yaml").exists() and RunDir.open(run).checkpoints()):
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.1)
    time.sleep(random.Random().uniform(0.0, 3.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    kept = RunDir.open(run).checkpoints()
    assert kept, "a checkpoint completed before the kill survives it"
    last = kept[-1].step
    done = subprocess.run(
        [*cmd, f"train.total_timesteps={last + 256}", "--resume"], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"from step {last:,d}" in done.stdout
    steps = [r["step"] for r in read_metrics(run)]
    assert steps == sorted(set(steps)) and steps[-1] >= last + 256  # one line per step, in order
    assert (run / "policy.pt2").exists()
    assert not list((run / "ckpt").glob(".tmp-*"))  # the half-written one is cleaned up
