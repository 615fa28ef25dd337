"""A task is one file: a new task, written outside the package and registered, trains and is evaluated.

SPIN below is the whole of a task (turn on the spot at a commanded yaw rate): its default config and
reward scales, its reward terms (one of its own), its command sampler, its own termination (a tilt
past 20 deg ends the episode, where balance allows 50) and its suite of two scenarios. The test
writes it to a file, imports and registers it, then trains a tiny Brax run on it through the command
line and reads the run's metrics and eval report: no other file of the package knows of it.
"""

import dataclasses
import importlib.util
import json

import gymnasium
import numpy as np
import pytest
from tiny import BRAX

from twowheel import envs
from twowheel.envs import tasks
from twowheel.envs.cpu_batch import CpuBatch
from twowheel.envs.task import Task
from twowheel.train import cli
from twowheel.train.config import ConfigError, load_config

SPIN = '''"""Spin: turn on the spot at a commanded yaw rate, upright; a tilt past 20 deg ends the episode."""

import numpy as np

from twowheel.envs import rewards
from twowheel.envs.config import EnvConfig
from twowheel.envs.scenario import Draws, Episode, Scenario, Suite
from twowheel.envs.task import Step, Task, closeness

TILT_LIMIT_DEG = 20.0  # a robot spinning this far off upright is on its way down
SCALES = {"alive": 1.0, "yaw_rate": 1.0, "on_the_spot": 1.0, "pitch": 1.0, "torque": 0.05, "fall": 10.0}


def terms(ctx: Step) -> dict:
    return {
        "alive": rewards.alive(ctx),
        "yaw_rate": rewards.yaw_rate(ctx),
        "on_the_spot": closeness(ctx.xp, ctx.ground_speed, 0.1),  # its own: no speed over the floor
        "pitch": rewards.pitch(ctx),
        "torque": rewards.torque(ctx),
        "fall": rewards.fall(ctx),
    }


def terminated(ctx: Step):
    xp, s = ctx.xp, ctx.reading
    limit = xp.deg2rad(TILT_LIMIT_DEG)
    return (xp.abs(s.pitch) > limit) | (xp.abs(s.roll) > limit)


def sample_command(xp, spec, u):
    """No speed; the full yaw rate to the left or right; a height anywhere in leg_range."""
    c = spec.cfg
    yaw_rate = xp.where(u[..., 1] < 0.5, -c.command_yaw_rate, c.command_yaw_rate)
    height = c.leg_range[0] + (c.leg_range[1] - c.leg_range[0]) * u[..., 3]
    return xp.stack([0.0 * yaw_rate, yaw_rate, height], axis=-1)


def scenarios(d: Draws) -> list:
    """A yaw-rate step to 1 rad/s from a 5 deg tilt (4 s); a 25 deg start, past its tilt limit (2 s)."""
    t = d.times(4)
    left = np.stack([0 * t, np.where(t > 0.5, 1.0, 0.0), d.leg + 0 * t], axis=1)
    spin, tilted = [], []
    for _ in range(d.episodes):
        spin.append(Episode(1.0, d.start(5.0, seed_u=d.rng.uniform()), d.model_u, left))
        tilted.append(Episode(25.0, d.start(25.0, seed_u=d.rng.uniform()), d.model_u, d.hold(2)))
    return [Scenario("spin_left", "tracking", spin), Scenario("spin_from_25deg", "tilt", tilted)]


TASK = Task(
    config=EnvConfig(task="spin", init_pitch_deg=5.0, command_yaw_rate=1.0, reward_scales=SCALES),
    terms=terms,
    terminated=terminated,
    sample_command=sample_command,
    suites=(Suite("spin", scenarios),),
    parity=("tracking",),
)
'''


@pytest.fixture(scope="module")
def spin(tmp_path_factory) -> Task:
    """SPIN from its own file, registered for this module's tests; the registry is process-wide, so
    the other tests of the run go on with the packaged tasks alone."""
    path = tmp_path_factory.mktemp("spin") / "spin.py"
    path.write_text(SPIN)
    spec = importlib.util.spec_from_file_location("spin", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tasks, "_TASKS", dict(tasks._TASKS))
        yield tasks.register(module.TASK)
    gymnasium.registry.pop(tasks.gym_id("spin"))


def test_a_registered_task_trains_and_is_evaluated_on_its_own_scenarios(spin, tmp_path, monkeypatch):
    from twowheel.train import controllers, launch
    from twowheel.train.eval.evaluate import evaluate

    config = tmp_path / "spin.yaml"
    config.write_text("task: spin\nalgo: brax_ppo\ntrain:\n  run_evals: false\n")
    run = tmp_path / "run"
    monkeypatch.setattr(launch, "finish", lambda run, result: None)  # its export and report: below
    # tiny.BRAX's sizes, without its eval.suite: a config that names none gets the task's own
    sizes = [o for o in BRAX if not o.startswith("eval.suite=")]
    assert cli.main(["train", str(config), *sizes, "--run-dir", str(run)]) == 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    logged = {k for r in rows for k in r if k.startswith("reward/")}
    assert logged == {f"reward/{k}" for k in spin.config.reward_scales}  # its terms, not balance's
    policy = controllers.load(str(run))
    cfg = load_config(run / "config.yaml")
    assert cfg.eval.suite == "spin"  # a config that names no suite is evaluated on its task's own
    results = evaluate([policy], cfg.eval.suite, cfg.eval.sim, cfg.eval.episodes, tmp_path / "report")
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["meta"]["suite"] == report["meta"]["task"] == "spin"  # on its own plant and termination
    assert (
        set(results[policy.name]) == set(report["results"][policy.name]) == {"spin_left", "spin_from_25deg"}
    )
    # whatever the controller, spin's own termination ends an episode that starts past its limit
    assert results[policy.name]["spin_from_25deg"]["success_rate"] == 0.0


def test_its_termination_is_its_own(spin):
    """From 25 deg, one step: a spin episode ends, a balance one (falls past 50 deg) goes on."""
    start = np.array([(25 / spin.config.init_pitch_deg + 1) / 2, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0])
    ended = {}
    for name in ("spin", "balance"):
        batch = CpuBatch(envs.resolve_config(name, {"init_pitch_deg": 5.0, "push_interval_s": 0.0}), 1)
        batch.reset([0], [{"start": start}])
        ended[name] = bool(batch.step(np.zeros((1, 4)))[2][0])
    assert ended == {"spin": True, "balance": False}
    env = gymnasium.make(tasks.gym_id("spin"))  # its C MuJoCo twin, registered with it
    obs, info = env.reset(seed=0)
    assert (
        abs(info["command"][1]) == 1.0 and env.step(env.action_space.sample())[4]["reward/on_the_spot"] >= 0
    )


def test_config_validation_names_the_registered_tasks(spin, tmp_path, capsys):
    bad = tmp_path / "hop.yaml"
    bad.write_text("task: hop\nalgo: brax_ppo\n")
    with pytest.raises(ConfigError, match=r"task: must be one of balance, drive, spin, got \"hop\""):
        load_config(bad)
    assert cli.main(["train", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "balance, drive, spin" in err and "hop" in err
    assert load_config(bad, ["task=spin"]).env == spin.config


def test_the_registry_refuses_a_taken_name_and_names_the_known_ones(spin):
    with pytest.raises(ValueError, match="task 'spin' is registered already"):
        tasks.register(spin)
    with pytest.raises(KeyError, match="unknown task 'hop'; known: balance, drive, spin"):
        tasks.get("hop")
    assert tasks.names() == ("balance", "drive", "spin")
    assert [s for s in tasks.suites()] == ["balance", "drive", "terrain", "spin"]


@pytest.mark.parametrize("name", ["balance", "drive"])
def test_each_packaged_tasks_terms_are_its_scales(name):
    batch = CpuBatch(envs.default_config(name), 2)
    batch.reset([0, 1])
    info = batch.step(np.zeros((2, 4)))[3]
    assert {k for k in info if k.startswith("reward/")} == {f"reward/{k}" for k in batch.cfg.reward_scales}


def test_a_term_without_a_scale_is_refused_naming_both(monkeypatch):
    drive = tasks.get("drive")
    extra = dataclasses.replace(drive, terms=lambda ctx: {**drive.terms(ctx), "hop": ctx.xp.ones(2)})
    monkeypatch.setitem(tasks._TASKS, "drive", extra)
    batch = CpuBatch(envs.default_config("drive"), 2)
    batch.reset([0, 1])
    with pytest.raises(ValueError, match="reward terms .*'hop'.* are not its reward_scales'"):
        batch.step(np.zeros((2, 4)))
