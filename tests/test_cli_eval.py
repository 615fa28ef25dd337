"""`twowheel eval`: the seed that draws the episodes, and the report's plots and wording."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def evaluate(out: Path, *args: str) -> dict:
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    cmd = [sys.executable, "-m", "twowheel", "eval", "lqr", "--suite", "drive", "--sim", "mujoco"]
    done = subprocess.run(
        [*cmd, "--episodes", "1", "--out", str(out), *args], capture_output=True, text=True, env=env, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((out / "report.json").read_text())


@pytest.fixture(scope="module")
def seed0(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("eval") / "seed0"
    return out, evaluate(out)


def test_another_seed_draws_other_episodes_and_the_same_seed_the_same(seed0, tmp_path):
    _, first = seed0
    again, other = evaluate(tmp_path / "again", "--seed", "0"), evaluate(tmp_path / "s1", "--seed", "1")
    assert first["meta"]["seed"] == 0 and other["meta"]["seed"] == 1
    assert again["results"] == first["results"]
    assert other["results"] != first["results"]


def test_the_report_says_one_episode_and_draws_its_plot(seed0):
    out, _ = seed0
    assert "1 episode per setting" in (out / "report.md").read_text()
    assert (out / "tracking.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "scenario, title",
    [
        ("track_speed_step", "speed step"),
        ("terrain_bumps_4cm", "bumps 4cm"),
        ("push_forward", "push forward"),
    ],
)
def test_panels_are_titled_in_words(scenario, title):
    from twowheel.train.eval.report import _title

    assert _title(scenario) == title
