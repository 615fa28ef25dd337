"""The robust suite and `eval --env`: each plant mismatch alone, kicks along the heading, a user's plant."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twowheel.envs import randomize, task
from twowheel.envs.cpu_batch import CpuBatch
from twowheel.envs.scenario import Episode
from twowheel.train.eval.evaluate import in_training_range
from twowheel.train.eval.rollout import MujocoSim
from twowheel.train.eval.scenarios import NOMINAL, ROBUST, SUITE_ENV, suite, suite_env

ROOT = Path(__file__).resolve().parents[1]


def _eval(out: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    cmd = [sys.executable, "-m", "twowheel", "eval", "lqr-raw", "--suite", "robust", "--sim", "mujoco"]
    return subprocess.run(
        [*cmd, "--episodes", "2", "--out", str(out), *args], capture_output=True, text=True, env=env, cwd=ROOT
    )


def test_every_mismatch_runs_alone_from_both_tilts_with_a_kick_along_the_heading():
    scenarios = suite("robust", 4)
    names = [s.name for s in scenarios]
    assert names[0] == "robust_nominal" and len(names) == 1 + sum(len(v) for _, v in ROBUST)
    for sc in scenarios:
        tilts = {round(45 * (2 * e.start[0] - 1)) for e in sc.episodes}
        assert tilts == {-10, 10}, sc.name
        assert all(e.push == (0.5, 0.0) and e.push_step == 400 for e in sc.episodes)
    com = next(s for s in scenarios if s.name == "robust_com_x_0.04").episodes[0].model_u
    nominal = NOMINAL.model_u()
    changed = np.flatnonzero(com != nominal)
    assert changed.tolist() == [randomize.ROBOT_DRAWS.index("com_x")]


def test_a_kick_goes_along_the_robot_heading_in_c_mujoco():
    """A robot facing +y (heading 90 deg) kicked 'forward' moves along +y, kicked 'sideways' along -x."""
    start = NOMINAL.draws(1, 0).start(seed_u=0.75, latency_u=0.0)  # heading pi (2 * 0.75 - 1) = 90 deg
    commands = np.tile([0.0, 0.0, 0.08], (2, 1))
    eps = [Episode(0.0, start, NOMINAL.model_u(), commands) for _ in range(2)]
    sim = MujocoSim(SUITE_ENV, eps, seed=0)
    before = sim.batch.qvel[:, :2].copy()
    sim.step(np.zeros((2, 4)), commands[0].repeat(2).reshape(3, 2).T, np.array([[0.5, 0.0], [0.0, 0.5]]))
    dv = sim.batch.qvel[:, :2] - before
    assert dv[0, 1] > 0.4 and abs(dv[0, 0]) < 0.1, dv
    assert dv[1, 0] < -0.4 and abs(dv[1, 1]) < 0.1, dv


def test_latency_past_a_control_period_waits_in_the_delay_line():
    """With 6 physics steps of latency (1.5 periods) a new torque acts only from the second step's
    third physics step: after one step the wheels have not felt it."""
    cfg = SUITE_ENV
    spec = task.TaskSpec.build(cfg, CpuBatch(cfg, 1).models[0])
    assert spec.delay_periods == 2
    index = task.delay_index(np, 6, np.arange(4), 4)
    assert index.tolist() == [2, 2, 1, 1]
    speeds = []
    for steps in (0, 6):
        b = CpuBatch(cfg, 1)
        start = NOMINAL.draws(1, 0).start(latency_u=NOMINAL.latency_u(steps))
        b.reset([0], [{"start": start, "model": NOMINAL.model_u(), "command": np.array([0.0, 0.0, 0.08])}])
        b.step(np.array([[1.0, 1.0, 0.0, 0.0]]))
        speeds.append(b.qvel[0, spec.layout.wheel_qvel].mean())
    assert abs(speeds[0]) > 1.0 and abs(speeds[1]) < 0.05, speeds


def test_training_range_says_which_levels_it_covers():
    from twowheel import envs

    env = envs.default_config("balance")  # friction 0.7-1.2, latency up to 1 step, COM 2 cm
    assert in_training_range(env, ("friction", 0.7)) and not in_training_range(env, ("friction", 0.5))
    assert in_training_range(env, ("com_x", 0.02)) and not in_training_range(env, ("com_x", 0.04))
    assert not in_training_range(env, ("latency", 2)) and in_training_range(env, None)


def test_a_users_plant_is_the_nominal_episodes_and_the_sweeps_still_reach_their_levels():
    plant = suite_env({"friction": [0.5, 0.5], "latency_substeps_max": 2})
    assert plant.values["friction"] == 0.5 and plant.latency == 2
    lo, hi = randomize.value_range(plant.env, "friction")
    u = plant.model_u()[randomize.ROBOT_DRAWS.index("friction")]
    assert abs(lo + (hi - lo) * u - 0.5) < 1e-9
    low = plant.model_u(friction=0.35)[randomize.ROBOT_DRAWS.index("friction")]
    assert abs(lo + (hi - lo) * low - 0.35) < 1e-9


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("robust") / "r"
    return out, _eval(out, "--env", "friction=[0.5, 0.5]", "obs_noise.gyro=0.1")


def test_eval_env_runs_the_suite_on_the_users_plant_and_records_it(report):
    out, done = report
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((out / "report.json").read_text())
    assert data["meta"]["env_overrides"] == {"friction": [0.5, 0.5], "obs_noise": {"gyro": 0.1}}
    assert "robust_friction_0.35" in data["results"]["lqr-raw"]
    assert "`friction=[0.5, 0.5]`" in (out / "report.md").read_text()
    assert (out / "robust.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "arg, words",
    [
        ("frcition=0.5", ["--env frcition=0.5", "unknown key", "friction"]),
        ("gyro_bias=5", ["gyro_bias", "at most"]),
    ],
)
def test_a_bad_env_key_exits_2_with_one_line(tmp_path, arg, words):
    done = _eval(tmp_path / "bad", "--env", arg)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), done.stderr
    assert not (tmp_path / "bad").exists()
