"""The shipped balance run: evaluates, exports, and its torch policy balances in C MuJoCo."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

from twowheel import envs  # noqa: F401  (registers the envs)
from twowheel.train.runs.policy_file import commands_to_actions

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints" / "shipped-balance-cpu"


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "policy.pt2"
    res = subprocess.run(
        [sys.executable, "-m", "twowheel", "export", str(SHIPPED), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return out


@pytest.mark.parametrize("seed", range(4))
def test_exported_shipped_policy_stays_upright_from_10_degrees_in_c_mujoco(exported, seed):
    policy, meta = load_with_torch(exported)
    env = gymnasium.make("TwoWheel-Balance-v0", init_pitch_deg=10.0)
    obs, _ = env.reset(seed=seed)
    start = np.array([0.0 if seed % 2 else 1.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])  # +-10 deg exactly
    obs, _ = env.reset(seed=seed, options={"start": start})
    state = torch.zeros(1, meta["state_size"])  # the policy's last observations (meta["obs_history"])
    for _ in range(500):  # 10 s with noise, latency, randomization and pushes (the env's defaults)
        with torch.no_grad():
            commands, state = policy(torch.as_tensor(obs[None]), state)
        obs, _, fell, truncated, _ = env.step(commands_to_actions(meta, commands.numpy())[0])
        assert not fell
        if truncated:
            break


def load_with_torch(path: Path) -> tuple[torch.nn.Module, dict]:
    """The README's deployment snippet: the program and its metadata, with torch alone."""
    extra = {"meta.json": ""}
    with open(path, "rb") as f:
        policy = torch.export.load(f, extra_files=extra).module()
    return policy, json.loads(extra["meta.json"])


def test_readme_deployment_snippet_runs(exported):
    policy, meta = load_with_torch(exported)
    assert meta["obs_history"] == 4 and meta["state_size"] == 1 + 3 * meta["obs_size"]
    commands, state = policy(torch.zeros(1, meta["obs_size"]), torch.zeros(1, meta["state_size"]))
    assert commands.shape == (1, 4) and state.shape == (1, meta["state_size"]) and meta["ctrl_dt"] == 0.02


def test_eval_shipped_against_lqr(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "twowheel",
            "eval",
            str(SHIPPED),
            "lqr",
            "--episodes",
            "1",
            "--sim",
            "mujoco",  # MJX's eval path: tests/test_cli_train.py
            "--out",
            str(tmp_path / "rep"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert set(report["results"]) == {"shipped-balance-cpu", "lqr"}
    assert report["results"]["shipped-balance-cpu"]["tilt_recovery"]["max_recoverable_tilt_deg"] >= 15
