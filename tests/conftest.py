"""Shared fixtures: compiled MJX functions and training runs are built once per test run (compiles
cost 10-60 s), for every test that reads them."""

import contextlib
import inspect
import io
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import pytest
from tiny import BRAX, train_sb3_run

ROOT = Path(__file__).resolve().parents[1]
TRAINING_EPISODE = 4  # steps of the `training` fixture's episodes: its tests end one

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "egl")
# JAX's XLA caches (GPU autotuning) put their folder's path into every program's cache key, so a
# program compiled into one cache folder would not load from a copy of it in another
# (cold_brax_run's). On the CPU they hold nothing.
os.environ.setdefault("JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES", "none")


@pytest.fixture(scope="module")
def spec():
    """The balance task's spec on the shipped model (test_export, test_policy_file)."""
    from twowheel.envs import default_config
    from twowheel.envs.robot import load_model
    from twowheel.envs.task import TaskSpec

    return TaskSpec.build(default_config("balance"), load_model())


@pytest.fixture(scope="module")
def meta(spec) -> dict:
    """An exported brax_ppo policy's metadata on that spec."""
    from twowheel.envs import default_config
    from twowheel.train.runs import policy_file

    return policy_file.make_meta(spec, ctrl_dt=default_config("balance").ctrl_dt, kind="brax_ppo")


@pytest.fixture(scope="module")
def lqr_case(tmp_path_factory):
    """The raw LQR (LQRPolicy) exported to a policy file: (path, the law) (test_export, test_policy_file)."""
    from twowheel.envs import default_config
    from twowheel.envs.robot import load_model
    from twowheel.train.controllers.export import export
    from twowheel.train.controllers.lqr import LQR
    from twowheel.train.laws.lqr import LQRPolicy

    policy = LQRPolicy.build(load_model(), default_config("balance").ctrl_dt)
    path = tmp_path_factory.mktemp("lqr") / "lqr.pt2"
    export(LQR(policy), path)
    return path, policy


@pytest.fixture(scope="session")
def training():
    """The training stack (privileged critic over a 3-frame history, our redraw, 4-step episodes),
    quiet sensors, jitted once for the tests that step it (test_wrappers, test_faults)."""
    import jax

    from twowheel import envs
    from twowheel.envs.wrappers import ObsHistory, PrivilegedObs, wrap_for_training

    quiet = {k: 0.0 for k in envs.default_config("balance").obs_noise}
    inner = ObsHistory(envs.make("balance", obs_noise=quiet), 3)
    env = wrap_for_training(PrivilegedObs(inner), episode_length=TRAINING_EPISODE)
    return env, jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="session")
def poisoned_brax_run(tmp_path_factory) -> tuple[int, str, Path]:
    """`twowheel train configs/balance_quick.yaml` at tiny.BRAX in this process, whose second
    checkpoint's policy weights come out of the update as NaN: (exit status, stdout, run dir).

    test_faults checks that it stops there and keeps the first; test_cli_train that its first epoch
    (the same config and seed as its tiny run's, trained again) logs the tiny run's numbers. One
    run for both: its training step loads from the cache (cold_brax_run put it there), but the
    tracing and the other programs still cost 10-15 s a run.
    """
    import jax
    import numpy as np

    from twowheel.train import cli
    from twowheel.train.agents import brax_ppo

    to_numpy, calls = brax_ppo.params_to_numpy, []

    def poisoned(params):
        out = to_numpy(params)
        calls.append(1)
        if len(calls) == 2:
            out["policy"] = jax.tree.map(lambda a: np.full_like(a, np.nan), out["policy"])
        return out

    run = tmp_path_factory.mktemp("poisoned") / "run"
    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.setattr(brax_ppo, "params_to_numpy", poisoned)
        code = cli.main(["train", str(ROOT / "configs/balance_quick.yaml"), *BRAX, "--run-dir", str(run)])
    return code, printed.getvalue(), run


class ColdRun(NamedTuple):
    """conftest.py's cold_brax_run."""

    run: Path  # the run directory (test_cli_train resumes it in place)
    out: subprocess.CompletedProcess
    cache: Path  # the compilation cache folder it started empty
    metrics: list[dict]  # metrics.jsonl as the training left it


@pytest.fixture(scope="session")
def cold_brax_run(tmp_path_factory) -> ColdRun:
    """`twowheel train configs/balance_quick.yaml` at tiny.BRAX, its final export and report
    included, in a fresh process on an empty compilation cache of its own.

    test_cli_train reads the run; test_compile_cache launches again on its cache, so the suite pays
    one cold compile for both. The programs are then copied into the suite's cache, where the
    in-process runs of the same shapes (poisoned_brax_run) load them as they would from this run.
    """
    from twowheel.train import cli
    from twowheel.train.runs.metrics import read_metrics

    base = tmp_path_factory.mktemp("cold_brax")
    run, cache = base / "run", base / "cache"
    args = ["train", "configs/balance_quick.yaml", *BRAX, "--run-dir", str(run)]
    out = subprocess.run(
        [sys.executable, "-m", "twowheel", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, cli.CACHE_ENV: str(cache)},
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    if suite_cache := os.environ.get(cli.CACHE_ENV):
        shutil.copytree(cache, suite_cache, dirs_exist_ok=True)
    return ColdRun(run, out, cache, read_metrics(run))


@pytest.fixture(scope="session")
def sb3_run(tmp_path_factory) -> Path:
    """tiny.SB3_CHECKPOINTED trained once in this process (tiny.train_sb3_run): its run directory.
    Tests copy it before they change it (test_damaged_checkpoints, test_run_lock)."""
    run = tmp_path_factory.mktemp("sb3_run") / "run"
    train_sb3_run(run)
    return run


@pytest.fixture(scope="session")
def pendulum_run() -> dict:
    """brax_ppo.train on tests/pendulum.py's pendulum at LEARNING, seed 0, every callback recorded:
    {'result', 'ckpts': [(step, numpy params)], 'progress': [dict]}. test_brax_learning checks that it
    learns; test_brax_ppo its reports, checkpoints, resume and inference, which any run's show (one
    run for both: a learning budget trains in seconds, its compiles take tens of seconds)."""
    from pendulum import LEARNING, LEARNING_EPISODE, Pendulum

    from twowheel.train.agents import brax_ppo

    ckpts: list[tuple[int, dict]] = []
    progress: list[dict] = []
    result = brax_ppo.train(
        Pendulum(),
        LEARNING,
        seed=0,
        episode_length=LEARNING_EPISODE,
        checkpoint_cb=lambda step, p: ckpts.append((step, p)),
        progress_cb=progress.append,
    )
    return {"result": result, "ckpts": ckpts, "progress": progress}


def pytest_collection_modifyitems(config, items) -> None:
    """Groups the tests for pytest-xdist (`--dist loadgroup`, scripts/test.sh): one group per file,
    and the files that name one of this file's run-wide fixtures (as an argument or through
    `request.getfixturevalue`) in one group, so each shared run and each module's compiled
    functions are built by one worker, once."""
    parent: dict[str, str] = {}

    def root(name: str) -> str:
        while parent.setdefault(name, name) != name:
            name = parent[name]
        return name

    def join(module: str, fixture: str) -> None:
        parent[root(module)] = root("fixture " + fixture)

    for item in items:
        for name, defs in item._fixtureinfo.name2fixturedefs.items():
            if defs[-1].scope == "session" and defs[-1].func.__module__ == __name__:
                join(item.module.__name__, name)
    for module in {item.module for item in items}:
        for name in re.findall(r"getfixturevalue\(\"(\w+)\"\)", inspect.getsource(module)):
            join(module.__name__, name)
    for item in items:
        item.add_marker(pytest.mark.xdist_group(root(item.module.__name__)))
