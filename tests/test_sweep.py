"""scripts/sweep.py: a variant that cannot start is a row of its own, and the sweep goes on."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("mode", [[], ["--parallel"]], ids=["one_after_another", "parallel"])
def test_a_bad_variant_is_reported_in_the_table_and_leaves_no_run(tmp_path, mode):
    out = tmp_path / "sweep"
    variants = ["typo=train.num_timestep=5", "range=env.reference_leash=[0.0,1.0]"]
    script, config = ROOT / "scripts/sweep.py", ROOT / "configs/drive_quick.yaml"
    cmd = [sys.executable, str(script), str(config), "--out", str(out), *mode, *variants]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    table = (out / "sweep.md").read_text().splitlines()
    assert table[2].startswith("| typo | `train.num_timestep=5` | failed (exit 2), no checkpoint |")
    assert table[3].startswith("| range | `env.reference_leash=[0.0,1.0]` | failed (exit 2), no checkpoint |")
    assert "train.num_timestep" in (out / "typo.log").read_text()  # the loader's one line, kept
    assert "reference_leash" in (out / "range.log").read_text()
    assert not (out / "typo").exists() and not (out / "range").exists()


def test_an_existing_run_dir_is_skipped_not_scored(tmp_path):
    out = tmp_path / "sweep"
    (out / "again").mkdir(parents=True)
    script, config = ROOT / "scripts/sweep.py", ROOT / "configs/drive_quick.yaml"
    cmd = [sys.executable, str(script), str(config), "--out", str(out), "again="]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "sweep.md").read_text().splitlines()[2].startswith("| again | `` | skipped: ")
    assert not (out / "again.log").exists()  # nothing was launched


def test_wait_all_stops_what_outruns_the_deadline_and_times_each_run():
    sys.path.insert(0, str(ROOT / "scripts"))
    from sweep import wait_all

    slow = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    quick = subprocess.Popen([sys.executable, "-c", "pass"])
    t0 = time.time()
    (slow_rc, slow_s), (quick_rc, quick_s) = wait_all([slow, quick], stop_at=t0 + 3.0)
    assert slow_rc == "stopped at the deadline" and 3.0 <= slow_s < 10.0
    assert quick_rc == 0 and quick_s < 3.0
    assert slow.poll() is not None  # nothing is left running


def test_the_lqr_meets_the_sweeps_holds_its_ground_and_drive_has_no_drift():
    sys.path.insert(0, str(ROOT / "scripts"))
    from sweep import scored

    from twowheel.train import controllers

    lqr = controllers.load("lqr").act
    figures, drift = scored("balance", lqr, 1, sim="mujoco")  # the figures; MJX's rollouts: test_cli_train
    assert len(figures.success) == 3 and np.isnan(figures.error)  # the tilt sweep and both push sweeps
    assert figures.success[0] >= 8 / 9  # every tilt to 40 deg; 45, the sweep's end, may fall
    drift_m, sway_m = (float(v) for v in drift.split(" / "))
    assert drift_m < 0.1 and sway_m < 0.05  # the LQR: ~0.01 m each; a rocking policy ~0.3
    figures, drift = scored("drive", lqr, 1, sim="mujoco")
    assert len(figures.rmse) == 5 and np.isfinite(figures.error) and drift == ""  # 5 tracking, no standing
