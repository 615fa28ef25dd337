"""One process per run directory: a second writer is refused at once, naming the holder's pid."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tiny import SB3_CHECKPOINTED

from twowheel.train.runs.lock import LOCK, LockError, owning
from twowheel.train.runs.metrics import read_metrics

ROOT = Path(__file__).resolve().parents[1]


def test_a_held_run_dir_is_refused_and_released_on_exit(tmp_path):
    run = tmp_path / "run"
    with owning(run):
        assert (run / LOCK).read_text().strip() == str(os.getpid())
        with pytest.raises(LockError) as e, owning(run):
            pass
        assert f"pid {os.getpid()}" in str(e.value) and str(run) in str(e.value)
    assert not run.exists()  # nothing was written under it: the lock and the made directory go again
    run.mkdir()
    (run / LOCK).write_text("12345\n")  # left by a holder killed with -9: the OS released its lock
    with owning(run):
        pass


def test_a_run_dir_under_a_file_is_refused(tmp_path):
    (tmp_path / "file").write_text("not a directory")
    with pytest.raises(LockError) as e, owning(tmp_path / "file" / "run"):
        pass
    assert "cannot create the run directory" in str(e.value)


def test_two_concurrent_resumes_one_runs_the_other_exits_2_at_once(sb3_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(sb3_run, run)  # conftest.py: tiny.SB3_CHECKPOINTED, trained once
    cmd = [sys.executable, "-m", "twowheel", "train", "configs/balance_sb3.yaml", *SB3_CHECKPOINTED]
    cmd += ["train.total_timesteps=1000000", "--run-dir", str(run), "--resume"]
    first = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 300
        while not (run / LOCK).is_file() or not (run / LOCK).read_text().strip():
            assert first.poll() is None and time.time() < deadline, first.stderr.read()[-2000:]
            time.sleep(0.1)
        t0 = time.time()
        second = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
        took = time.time() - t0
        assert second.returncode == 2, second.stderr[-2000:]
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and f"in use by another twowheel process (pid {first.pid})" in lines[0], lines
        assert "[train]" not in second.stdout and took < 60  # refused before any training started
        assert first.poll() is None  # the first goes on
        while len(read_metrics(run)) < 6:  # it resumed at 512 and logs on past the refusal
            assert first.poll() is None and time.time() < deadline
            time.sleep(0.2)
    finally:
        first.send_signal(signal.SIGTERM)
        out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err[-2000:]
    assert "from step 512" in out and "stopped at step" in out
    records = read_metrics(run)
    assert [r["step"] for r in records] == sorted({r["step"] for r in records})  # one writer's lines
    assert not (run / LOCK).exists()
