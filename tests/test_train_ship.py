"""scripts/train_ship.sh, gpu_train.sh's train step: a shipped run is replaced only by a finished one."""

import subprocess
import sys
from pathlib import Path

import pytest
from tiny import SB3_CHECKPOINTED

ROOT = Path(__file__).resolve().parents[1]


def ship(dest: Path, *overrides: str, timeout_s: str = "") -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "TWOWHEEL": f"{sys.executable} -m twowheel"}
    if timeout_s:
        env["TIMEOUT_S"] = timeout_s
    return subprocess.run(
        ["bash", "scripts/train_ship.sh", "configs/balance_sb3.yaml", str(dest), *overrides],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=900,
    )


@pytest.fixture
def shipped(tmp_path) -> Path:
    """A stand-in for the tracked checkpoints/shipped-<config>: an older run's files."""
    dest = tmp_path / "shipped-balance_sb3"
    dest.mkdir()
    (dest / "config.yaml").write_text("old: run\n")
    return dest


@pytest.mark.slow
def test_a_finished_training_replaces_the_shipped_run(shipped):
    out = ship(shipped, *SB3_CHECKPOINTED)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.splitlines()[-1] == str(shipped)
    assert "old: run" not in (shipped / "config.yaml").read_text()
    assert (shipped / "eval" / "report.json").is_file() and any((shipped / "ckpt").iterdir())
    assert sorted(p.name for p in shipped.parent.iterdir()) == [shipped.name]  # nothing left beside it


@pytest.mark.parametrize(
    "overrides, timeout_s, status",
    [(["train.n_envs=oops"], "", 2), (SB3_CHECKPOINTED, "1", 124)],
    ids=["bad-config", "cut-by-timeout"],
)
def test_an_unfinished_training_leaves_the_shipped_run(shipped, overrides, timeout_s, status):
    out = ship(shipped, *overrides, timeout_s=timeout_s)
    assert out.returncode == status, out.stderr[-3000:]
    assert (shipped / "config.yaml").read_text() == "old: run\n"
    assert "is unchanged" in out.stderr
    assert out.stdout.splitlines()[-1] != str(shipped)  # the line that names the run is the fresh one
