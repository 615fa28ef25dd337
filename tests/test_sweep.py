"""scripts/sweep.py: a variant that cannot start is a row of its own, and the sweep goes on."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_bad_variant_is_reported_in_the_table_and_leaves_no_run(tmp_path):
    out = tmp_path / "sweep"
    variants = ["typo=train.num_timestep=5", "range=env.reference_leash=[0.0,1.0]"]
    script, config = ROOT / "scripts/sweep.py", ROOT / "configs/drive_quick.yaml"
    cmd = [sys.executable, str(script), str(config), "--out", str(out), *variants]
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


def test_standing_drift_is_the_lqr_holding_its_ground_and_blank_for_drive():
    sys.path.insert(0, str(ROOT / "scripts"))
    from sweep import standing_drift

    from train import controllers

    drift = standing_drift("balance", controllers.load("lqr").act, 1)
    assert 0.0 <= float(drift) < 0.1  # the LQR drifts ~0.01 m in 30 s; a policy rolling away, metres
    assert standing_drift("drive", None, 1) == ""
