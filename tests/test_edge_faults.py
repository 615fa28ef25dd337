"""Faults at the edges: each one line of ours and exit 2 (or a clean finish), nothing lost."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from tiny import BRAX, SB3_CHECKPOINTED

from twowheel.train import cli
from twowheel.train.config.validate import ConfigError

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "configs/balance_quick.yaml")
SHIPPED = ROOT / "checkpoints/shipped-balance-cpu"


@pytest.fixture
def tiny_suite(monkeypatch):
    """evaluate()'s suite cut to two tilted starts (30 and 45 deg) of 1.2 s: a C MuJoCo eval in seconds."""
    from twowheel.train.eval import evaluate, scenarios

    tilt = scenarios.suite("balance", 1)[0]
    kept = [dataclasses.replace(e, commands=e.commands[:60]) for e in tilt.episodes if e.label in (30, 45)]
    monkeypatch.setattr(evaluate, "suite", lambda *args: [dataclasses.replace(tilt, episodes=kept)])


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    return lines[0]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_output_the_os_refuses_names_what_it_refused(capsys, monkeypatch):
    from twowheel.train import controllers

    monkeypatch.setattr(controllers, "load", lambda arg: pytest.fail("work started"))
    assert cli.main(["export", "lqr", "--out", "/proc/x.pt2"]) == 2
    line = _one_line(capsys)
    assert line == "twowheel export: --out /proc/x.pt2: cannot create /proc/x.pt2: No such file or directory"
    assert cli.main(["eval", "lqr", "--out", "/proc/report"]) == 2
    assert _one_line(capsys).endswith("cannot create /proc/report: No such file or directory")


def _strict(text: str):
    """JSON as the standard has it: NaN and Infinity are not numbers there."""
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in report.json"))


def test_a_nan_metric_is_null_in_report_json_and_the_report_says_why(tmp_path):
    from twowheel.train.eval import report

    metrics = {"success_rate": 0.0, "peak_torque": float("nan"), "control_effort": float("inf")}
    results = {"blows-up": {"tilt": metrics}, "lqr": {"tilt": {"success_rate": 1.0, "peak_torque": 3.1}}}
    meta = {"suite": "balance", "sim": "mujoco", "episodes": 1}
    report.write(tmp_path, results, meta)
    data = _strict((tmp_path / "report.json").read_text())
    assert data["results"]["blows-up"]["tilt"]["peak_torque"] is None
    assert data["results"]["blows-up"]["tilt"]["control_effort"] is None
    assert data["meta"]["nonfinite"] == ["blows-up/tilt/peak_torque", "blows-up/tilt/control_effort"]
    md = (tmp_path / "report.md").read_text()
    assert "| tilt | peak torque [N m] | n/a | 3.10 |" in md
    assert "n/a: the value is not a finite number" in md


def test_time_saturated_counts_from_the_lqrs_own_torque_cap(tiny_suite, tmp_path):
    from twowheel.train.controllers import load
    from twowheel.train.eval import evaluate

    lqr = load("lqr")
    cap = lqr.describe()["network"]["max_action"] * 5.0  # its traction cap, of the motors' 5 N m
    tilt = evaluate.evaluate([lqr], "balance", "mujoco", 1, tmp_path)["lqr"]["tilt_recovery"]
    assert 3.0 < cap < 3.3 and tilt["peak_torque"] == pytest.approx(cap, rel=1e-3)
    assert tilt["saturation_fraction"] > 0.1  # from 30 and 45 deg it sits at its cap
    assert "at the controller's torque cap (lqr 3.14 N m" in (tmp_path / "report.md").read_text()


class _BlowsUp:
    """A controller whose actions are NaN: C MuJoCo calls the simulation unstable and warns."""

    name, kind = "blows-up", "exported"

    def act(self, obs):
        return np.full((len(obs), 4), np.nan)

    def reset(self, batch_size):
        pass

    def torque_cap(self):
        return None


def test_mujoco_warnings_go_to_the_evals_own_log(tiny_suite, tmp_path, monkeypatch, capfd):
    from twowheel.train.eval import evaluate

    monkeypatch.chdir(tmp_path)  # where MuJoCo's own handler appends MUJOCO_LOG.TXT
    out = tmp_path / "report"
    evaluate.evaluate([_BlowsUp()], "balance", "mujoco", 1, out)
    captured = capfd.readouterr()
    assert "WARNING" not in captured.err and not (tmp_path / "MUJOCO_LOG.TXT").exists()
    log = (out / "mujoco.log").read_text()
    assert "Nan, Inf or huge value" in log
    assert f"C MuJoCo warned {len(log.splitlines())} times" in captured.out
    tilt = _strict((out / "report.json").read_text())["results"]["blows-up"]["tilt_recovery"]
    assert tilt["peak_torque"] is None  # NaN torques: null, and report.md says why
    assert "n/a: the value is not a finite number" in (out / "report.md").read_text()


XLA_CACHE_HIT = """
import sys
from twowheel.train import cli

def two_jits(args):  # one program twice: the second loads the first's compile from the cache
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    for _ in range(2):
        jax.jit(lambda x: jnp.sin(x) @ x.T + 1)(jnp.ones((8, 8))).block_until_ready()

cli._model = two_jits
sys.exit(cli.main(sys.argv[1:]))
"""


def test_xla_log_lines_stay_off_stderr_unless_debug(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "TF_CPP_MIN_LOG_LEVEL"}
    env.update(JAX_PLATFORMS="cpu", JAX_COMPILATION_CACHE_DIR=str(tmp_path / "cache"))
    for args, shown in ((["model"], False), (["model", "--debug"], True)):
        done = subprocess.run(
            [sys.executable, "-c", XLA_CACHE_HIT, *args],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert ("pjrt_executable.cc" in done.stderr) == shown, done.stderr[-2000:]


def test_a_second_eval_into_a_held_out_directory_exits_2(tmp_path, capsys, monkeypatch):
    from twowheel.train.eval import evaluate
    from twowheel.train.runs.lock import owning

    runs = []
    monkeypatch.setattr(evaluate, "evaluate", lambda *args, **kwargs: runs.append(args[-1]))
    out = tmp_path / "report"
    args = ["eval", "lqr", "--episodes", "1", "--out", str(out)]
    with owning(out):  # a first eval holds it while it runs, as train holds its run dir
        for force in ([], ["--force"]):
            assert cli.main([*args, *force]) == 2
            line = _one_line(capsys)
            assert line.startswith(f"twowheel eval: --out {out} is in use by another twowheel process"), line
    assert not runs and not out.exists()  # the refused ones wrote nothing
    assert cli.main(args) == 0 and runs == [out]


def _full_disk(*args):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_at_the_first_write_exits_2_naming_the_file_and_leaves_nothing(
    tmp_path, capsys, monkeypatch
):
    run = tmp_path / "run"
    with monkeypatch.context() as full:
        full.setattr(os, "fsync", _full_disk)  # what a full disk says once the data has no room
        assert cli.main(["train", QUICK, *BRAX, "--run-dir", str(run)]) == 2
    line = _one_line(capsys)
    assert f"{run / 'config.yaml'}: cannot write: the disk is full on /" in line, line
    assert not run.exists()  # a rerun starts afresh


def test_a_run_dir_holding_only_empty_layout_folders_counts_as_empty(tmp_path):
    from twowheel.train.config import load_config
    from twowheel.train.runs.run_dir import RunDir

    run = tmp_path / "run"
    for leftover in ("ckpt", "tensorboard"):  # what a start that died before config.yaml leaves
        (run / leftover).mkdir(parents=True)
    RunDir.create(run, load_config(QUICK, BRAX))
    assert (run / "config.yaml").is_file()


def test_a_full_disk_mid_run_keeps_the_checkpoints_and_says_how_to_go_on(tmp_path, capsys, monkeypatch):
    from twowheel.train.runs.run_dir import RunDir

    save, calls = RunDir.save_checkpoint, []

    def filling(self, *args, **kwargs):  # the disk fills while the second checkpoint is written
        calls.append(1)
        if len(calls) == 2:
            monkeypatch.setattr(os, "fsync", _full_disk)
        return save(self, *args, **kwargs)

    monkeypatch.setattr(RunDir, "save_checkpoint", filling)
    run = tmp_path / "run"
    assert cli.main(["train", "configs/balance_sb3.yaml", *SB3_CHECKPOINTED, "--run-dir", str(run)]) == 2
    monkeypatch.undo()
    line = _one_line(capsys)
    assert line.startswith(f"twowheel train: {run / 'ckpt' / '000000000256'}: cannot write: the disk is full")
    assert line.endswith(
        f"step 128; free space, then: twowheel train {run / 'config.yaml'} --run-dir {run} --resume"
    )
    kept = RunDir.open(run)
    assert [c.step for c in kept.checkpoints()] == [128] and not list(kept.ckpt_dir.glob(".tmp-*"))
    kept.load_checkpoint()  # whole: its sha256 matches


def test_a_full_disk_while_writing_a_report_names_its_folder(tiny_suite, tmp_path, capsys, monkeypatch):
    from twowheel.train.eval import report

    monkeypatch.setattr(report, "write", _full_disk)  # a write() that fails names no file
    out = tmp_path / "report"
    assert cli.main(["eval", "lqr", "--sim", "mujoco", "--episodes", "1", "--out", str(out)]) == 2
    assert _one_line(capsys).startswith(f"twowheel eval: {out}: cannot write: the disk is full on /")


def _not_compiled(*args, **kwargs):
    raise AssertionError("training started: the refusal came after the compile")


def _edited_run(tmp_path: Path, old: str, new: str) -> Path:
    """A copy of the shipped CPU balance run (config and checkpoint) with its config.yaml edited."""
    run = tmp_path / "run"
    shutil.copytree(
        SHIPPED, run, ignore=shutil.ignore_patterns("eval*", "tensorboard", "*.png", "policy.pt2*")
    )
    config = run / "config.yaml"
    assert old in config.read_text()
    config.write_text(config.read_text().replace(old, new))
    return run


def test_resume_after_config_yaml_grew_the_policy_is_refused_before_compiling(tmp_path, capsys, monkeypatch):
    from twowheel.train import launch

    monkeypatch.setattr(launch, "train", _not_compiled)
    run = _edited_run(tmp_path, "policy_hidden: [64, 64, 64]", "policy_hidden: [96, 96, 96]")
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*")}
    assert cli.main(["train", str(run / "config.yaml"), "--run-dir", str(run), "--resume"]) == 2
    line = _one_line(capsys)
    assert "--resume needs the run's own config, but train.policy_hidden is [96, 96, 96]" in line, line
    assert "[64, 64, 64] in its checkpoint at step" in line, line
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*")} == before  # the run is untouched


def test_resume_after_config_yaml_changed_an_sb3_net_is_refused(tmp_path, capsys, monkeypatch):
    from twowheel.train import launch
    from twowheel.train.agents import sb3_ppo
    from twowheel.train.config import load_config
    from twowheel.train.runs.run_dir import RunDir, checkpoint_meta

    cfg = load_config("configs/balance_sb3.yaml", SB3_CHECKPOINTED)  # net_arch [16, 16]
    run = RunDir.create(tmp_path / "run", cfg)
    model = sb3_ppo.new_model(sb3_ppo.make_vec_env(cfg.env, 1), cfg.train, 0)
    zipped = io.BytesIO()
    model.save(zipped)
    run.save_checkpoint(128, zipped.getvalue(), checkpoint_meta(cfg))
    run.config_path.write_text(
        run.config_path.read_text().replace("net_arch: [16, 16]", "net_arch: [32, 32]")
    )
    monkeypatch.setattr(launch, "train", _not_compiled)  # SB3 would train the zip's [16, 16] unasked
    assert cli.main(["train", str(run.config_path), "--run-dir", str(run.path), "--resume"]) == 2
    line = _one_line(capsys)
    assert "train.net_arch is [32, 32] in" in line and "[16, 16] in its checkpoint at step 128" in line, line


def test_the_brax_check_names_each_key_a_checkpoint_does_not_fit():
    from twowheel.train.agents.brax_ppo import config_mismatch
    from twowheel.train.config import load_config

    hp = load_config(QUICK).train  # obs_history 4, privileged critic, policy [64, 64, 64]

    def params(inputs, policy=(64, 64, 64), privileged=True):
        sizes = [inputs, *policy, 8]
        layers = {f"hidden_{i}": {"kernel": np.zeros(k)} for i, k in enumerate(zip(sizes, sizes[1:]))}
        value = [40, *hp.value_hidden, 1]
        out = {"policy": {"params": layers}, "value": {"params": {}}}
        out["value"]["params"] = {
            f"hidden_{i}": {"kernel": np.zeros(k)} for i, k in enumerate(zip(value, value[1:]))
        }
        return {**out, "value_normalizer": {}} if privileged else out

    assert config_mismatch(params(84), hp, 21, 6) is None
    assert config_mismatch(params(84, (64, 64)), hp, 21, 6) == ("train.policy_hidden", [64, 64], [64, 64, 64])
    assert config_mismatch(params(42), hp, 21, 6) == ("train.obs_history", 2, 4)
    assert config_mismatch(params(108), hp, 21, 6) == ("train.estimate_obs", True, False)
    assert config_mismatch(params(84, privileged=False), hp, 21, 6) == (
        "train.privileged_critic",
        False,
        True,
    )


SIZES = {  # name: (overrides of tiny.BRAX, words the one line must hold)
    "more evaluations than updates": (
        ["train.num_evals=1000000000"],
        ["override train.num_evals=1000000000: must be at most 9: 4,096 env steps make 8 updates of 512"],
    ),
    "a billion envs": (
        ["train.num_envs=1000000000", "train.batch_size=250000000", "train.num_evals=2"],
        ["override train.batch_size=250000000: the run needs at least", "TB", "16.0 GB of RAM", "env state"],
    ),
    "layers of 100,000": (
        ["train.policy_hidden=[100000,100000]"],
        ["override train.policy_hidden=[100000,100000]: the run needs at least 160.", "parameters and Adam"],
    ),
}


@pytest.mark.parametrize("name", list(SIZES))
def test_sizes_that_cannot_fit_are_refused_before_anything_compiles(name, tmp_path, capsys, monkeypatch):
    from twowheel.train import launch
    from twowheel.train.agents import memory

    monkeypatch.setattr(memory, "host_ram", lambda: 16 * 10**9)  # the same machine wherever it runs
    monkeypatch.setattr(launch, "train", _not_compiled)
    overrides, words = SIZES[name]
    run = tmp_path / "run"
    assert cli.main(["train", QUICK, *BRAX, *overrides, "--run-dir", str(run)]) == 2
    line = _one_line(capsys)
    assert all(w in line for w in words), line
    assert not run.exists()


def test_the_shipped_configs_fit_and_a_gpu_is_sized_by_its_own_memory(monkeypatch):
    import jax

    from twowheel.train.agents import memory
    from twowheel.train.config import load_config

    monkeypatch.setattr(memory, "host_ram", lambda: 16 * 10**9)
    for config in sorted((ROOT / "configs").glob("*.yaml")):
        memory.check(load_config(config), config)  # none refused on a 16 GB box

    class GPU:
        platform, device_kind = "gpu", "NVIDIA H100"

        def __init__(self, limit):
            self.limit = limit

        def memory_stats(self):
            return None if self.limit is None else {"bytes_limit": self.limit}

    gpu = load_config(ROOT / "configs/balance.yaml")
    monkeypatch.setattr(jax, "local_devices", lambda: [GPU(80 * 10**9)])
    assert memory.available(gpu) == (80 * 10**9, "on 1 NVIDIA H100")
    monkeypatch.setattr(jax, "local_devices", lambda: [GPU(10**8)])  # 100 MB: the env state alone is more
    with pytest.raises(
        ConfigError, match=r"configs/balance.yaml: train.batch_size: .* has 100.0 MB on 1 NVIDIA"
    ):
        memory.check(gpu, "configs/balance.yaml")
    monkeypatch.setattr(jax, "local_devices", lambda: [GPU(None)])  # a backend that does not say: no check
    assert memory.available(gpu) is None
