"""SIGTERM mid-training: a checkpoint is written, the process exits cleanly, --resume goes on."""

import signal
import subprocess
import sys
import time
from pathlib import Path

from tiny import SB3_STEPPING

ROOT = Path(__file__).resolve().parents[1]
SB3 = ["configs/balance_sb3.yaml", *SB3_STEPPING, "checkpoint_every=100000"]


def test_sigterm_checkpoints_and_resume_continues(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "twowheel", "train", *SB3, "--run-dir", str(run)]
    proc = subprocess.Popen(
        [*cmd, "train.total_timesteps=1000000"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 300
    while not (run / "metrics.jsonl").exists() or not (run / "metrics.jsonl").read_text().strip():
        assert proc.poll() is None and time.time() < deadline, (
            proc.stderr.read() if proc.poll() else "timeout"
        )
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    assert "stopped at step" in out and "Traceback" not in err
    steps = [int(p.name) for p in (run / "ckpt").iterdir()]
    assert steps and max(steps) < 1_000_000  # a checkpoint of the interrupted run, well before the end
    assert not (run / "policy.pt2").exists()  # an interrupted run is not finished
    done = subprocess.run(
        [*cmd, f"train.total_timesteps={max(steps) + 256}", "--resume"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"from step {max(steps):,d}" in done.stdout
    assert (run / "policy.pt2").exists()
