"""scripts/noise_ablation.py: the suite with named sensor noises off; bad names exit 2."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "noise_ablation.py"


def ablate(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, env=env)


def test_unknown_noise_is_one_line_exit_2():
    done = ablate("gravity,compass", "eval", "lqr")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "noise_ablation: no sensor noise named compass "
        "(the suite has gravity, gyro, wheel_speed, leg_pos, leg_vel, pos_error, heading_error)"
    ]


def test_noise_off_takes_the_lqr_jitter_away(tmp_path: Path):
    """Driving straight, `lqr`'s only yaw-rate error is what the noisy gyro feeds it."""
    yaw = {}
    for off in ("leg_pos", "all"):  # leg_pos: a noise the yaw loop does not read, so the same suite
        out = tmp_path / off
        done = ablate(
            off, "eval", "lqr", "--suite", "drive", "--sim", "mujoco", "--episodes", "1", "--out", str(out)
        )
        assert done.returncode == 0, done.stderr[-2000:]
        report = json.loads((out / "report.json").read_text())
        yaw[off] = report["results"]["lqr"]["track_speed_step"]["yaw_rate_rmse_rad_s"]
    assert yaw["leg_pos"] > 0.005
    assert yaw["all"] < 0.2 * yaw["leg_pos"]
