"""`twowheel train | eval | export` end to end at tiny budgets: the run directory, resume, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tiny import BRAX, EVAL, TIMING

from twowheel.train import cli
from twowheel.train.runs.metrics import read_metrics

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "brax_ppo": BRAX,
    "sb3_ppo": [
        "train.total_timesteps=512",
        "train.n_envs=2",
        "train.n_steps=128",
        "train.batch_size=64",
        "train.log_every=256",
        "checkpoint_every=256",
        "train.net_arch=[16,16]",
        *EVAL,
    ],
}
CONFIG = {"brax_ppo": "configs/balance_quick.yaml", "sb3_ppo": "configs/balance_sb3.yaml"}


def twowheel(*args, timeout=900):
    return subprocess.run(
        [sys.executable, "-m", "twowheel", *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )


@pytest.fixture(scope="module", params=["brax_ppo", "sb3_ppo"])
def tiny_run(request, tmp_path_factory):
    """(algorithm, run dir, the finished `twowheel train`): brax_ppo's is conftest.py's cold_brax_run."""
    algo = request.param
    if algo == "brax_ppo":
        cold = request.getfixturevalue("cold_brax_run")
        return algo, cold.run, cold.out
    run = tmp_path_factory.mktemp(algo) / "run"
    out = twowheel("train", CONFIG[algo], *TINY[algo], "--run-dir", str(run))
    assert out.returncode == 0, out.stderr[-3000:]
    return algo, run, out


def test_tiny_run_leaves_the_full_run_directory(tiny_run):
    algo, run, out = tiny_run
    assert "[train]" in out.stdout and "steps/s" in out.stdout and "ETA" in out.stdout
    for name in (
        "config.yaml",
        "metrics.jsonl",
        "training_curve.png",
        "policy.pt2",
        "policy.pt2.json",
        "eval/report.json",
        "eval/report.md",
    ):
        assert (run / name).is_file(), name
    assert any((run / "ckpt").iterdir())
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tensorboard").iterdir())
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert rows and all("step" in r for r in rows)
    assert any("reward/alive" in r for r in rows)  # every reward term is logged
    report = json.loads((run / "eval/report.json").read_text())
    assert set(report["results"]) == {"run", "lqr"}
    # the config's eval.sim and eval.suite (balance_quick's defaults: mjx, balance)
    assert report["meta"]["sim"] == "mujoco" and report["meta"]["suite"] == "drive"


def test_the_brax_runs_history_policy_exports_with_its_frames(tiny_run, tmp_path):
    """balance_quick's 4-frame history and privileged critic: the exported program carries the frames
    (before the resume below moves the newest checkpoint past policy.pt2's)."""
    from twowheel.train import controllers
    from twowheel.train.controllers.exported import ExportedPolicy

    algo, run, _ = tiny_run
    if algo != "brax_ppo":
        pytest.skip("the history is a brax_ppo option")
    ctrl = controllers.load(str(run))
    exported = ExportedPolicy(run / "policy.pt2")
    assert ctrl.frames == 4 and exported.meta["obs_history"] == 4
    assert exported.meta["state_size"] == 1 + 3 * 21 and exported.meta["checkpoint_step"] == ctrl.step
    rng = np.random.default_rng(0)
    for c in (ctrl, exported):
        c.reset(4)
    for _ in range(5):
        obs = rng.normal(size=(4, 21)).astype(np.float32)
        np.testing.assert_allclose(exported.act(obs), np.clip(ctrl.act(obs), -1, 1), rtol=0, atol=1e-5)


def test_the_exported_policy_is_the_newest_checkpoints(tiny_run):
    """The run's end exports the policy training returned, from memory: its newest checkpoint's, to
    the step and the action (before the resume below moves the newest checkpoint past it)."""
    from twowheel.train import controllers
    from twowheel.train.controllers.exported import ExportedPolicy

    _, run, _ = tiny_run
    ctrl, exported = controllers.load(str(run)), ExportedPolicy(run / "policy.pt2")
    assert exported.meta["checkpoint_step"] == ctrl.step == max(int(p.name) for p in (run / "ckpt").iterdir())
    obs = np.random.default_rng(1).normal(size=(4, 21)).astype(np.float32)
    for c in (ctrl, exported):
        c.reset(4)
    np.testing.assert_allclose(exported.act(obs), np.clip(ctrl.act(obs), -1, 1), rtol=0, atol=1e-5)


def train_in_process(monkeypatch, *args: str) -> int:
    """`twowheel train ARGS` in this process, without the final export and report (tiny_run has them)."""
    from twowheel.train import launch

    monkeypatch.setattr(launch, "finish", lambda run, result: None)
    return cli.main(["train", *args])


def test_same_config_and_seed_give_the_same_metrics(tiny_run, tmp_path, monkeypatch, request):
    """Determinism on the CPU: a second run of the same config and seed logs the same numbers.

    brax_ppo's second run is conftest.py's poisoned_brax_run (test_faults' NaN run): tiny.BRAX at the
    same seed, trained in this process as the SB3 one here; it stops at its second checkpoint, whose
    weights it spoils, before that epoch's row, so its first epoch's row is what it logs and must match.
    """
    algo, run, _ = tiny_run
    if algo == "brax_ppo":
        again = request.getfixturevalue("poisoned_brax_run")[2]
    else:
        again = tmp_path / "again"
        assert train_in_process(monkeypatch, CONFIG[algo], *TINY[algo], "--run-dir", str(again)) == 0
    first = {r["step"]: r for r in read_metrics(run)}
    again = read_metrics(again)
    assert again and all(r["step"] in first for r in again)
    for r in again:
        assert {k: v for k, v in r.items() if k not in TIMING} == {
            k: v for k, v in first[r["step"]].items() if k not in TIMING
        }


def test_resume_continues_from_the_newest_checkpoint(tiny_run, monkeypatch, capsys):
    algo, run, _ = tiny_run
    key = "train.num_timesteps=6144" if algo == "brax_ppo" else "train.total_timesteps=1024"
    before = max(int(p.name) for p in (run / "ckpt").iterdir())
    args = [CONFIG[algo], *TINY[algo], key, "--run-dir", str(run), "--resume"]
    assert train_in_process(monkeypatch, *args) == 0
    assert f"from step {before:,d}" in capsys.readouterr().out
    after = max(int(p.name) for p in (run / "ckpt").iterdir())
    assert after > before


def test_a_second_run_into_the_same_directory_is_refused(tiny_run):
    algo, run, _ = tiny_run
    stamp = (run / "config.yaml").stat().st_mtime_ns
    out = twowheel("train", CONFIG[algo], *TINY[algo], "--run-dir", str(run))
    assert out.returncode == 2 and "--resume" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert (run / "config.yaml").stat().st_mtime_ns == stamp


def test_exported_policy_evaluates(tiny_run, tmp_path):
    """`twowheel eval policy.pt2` (MJX's rollout of an exported history policy: tests/test_export.py)."""
    _, run, _ = tiny_run
    args = ["eval", str(run / "policy.pt2"), "--suite", "drive", "--episodes", "1", "--sim", "mujoco"]
    out = twowheel(*args, "--out", str(tmp_path / "r"))
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "r" / "report.md").is_file()


@pytest.mark.parametrize(  # the whole list, in process: tests/test_bad_input.py
    "args, needle",
    [
        (["train", "configs/balance_quick.yaml", "train.num_env=3"], "train.num_envs"),
        (["eval", "checkpoints/no-such-run"], "no-such-run"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(args, needle, tmp_path):
    out = twowheel(*args, "--run-dir", str(tmp_path / "r")) if args[0] == "train" else twowheel(*args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in out.stderr
    assert not (tmp_path / "r").exists()


def test_the_compile_cache_defaults_to_the_users_cache_folder(monkeypatch, tmp_path):
    monkeypatch.delenv(cli.CACHE_ENV, raising=False)
    monkeypatch.delenv(cli.CACHE_MIN_S_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cli.default_compile_cache()
    assert cli.os.environ[cli.CACHE_ENV] == str(tmp_path / "twowheel" / "jax")
    assert cli.os.environ[cli.CACHE_MIN_S_ENV] == "0"  # the small programs are kept too
    monkeypatch.setenv(cli.CACHE_ENV, "/elsewhere")  # a choice of the user's stays
    cli.default_compile_cache()
    assert cli.os.environ[cli.CACHE_ENV] == "/elsewhere"
