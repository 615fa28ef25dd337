"""scripts/seeds_table.py: one column per seed's report, median (range), the baseline; bad input exits 2."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "seeds_table.py"
_spec = importlib.util.spec_from_file_location("seeds_table", SCRIPT)
seeds_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(seeds_table)

META = {"suite": "balance", "sim": "mujoco", "episodes": 16, "seed": 0}


def report(name: str, drift: float, success: float, lqr_drift: float = 0.02) -> dict:
    """A report of one trained run and `lqr` on the standing and tilt scenarios."""
    return {
        "meta": META,
        "results": {
            name: {
                "standing_30s": {"success_rate": 1.0, "drift_m": drift},
                "tilt_recovery": {"success_rate": success},
            },
            "lqr": {
                "standing_30s": {"success_rate": 1.0, "drift_m": lqr_drift},
                "tilt_recovery": {"success_rate": 0.94},
            },
        },
    }


def test_each_seed_a_column_then_median_and_range_then_the_baseline():
    seeds = [(0.017, 1.0), (0.013, 1.0), (0.019, 0.9)]
    reports = {f"s{i}": report(f"s{i}", d, s) for i, (d, s) in enumerate(seeds)}
    rows = seeds_table.table(reports, "lqr")
    assert rows[0] == "| scenario | figure | s0 | s1 | s2 | median (range) | lqr |"
    assert "| standing_30s | success rate | 100% | 100% | 100% | 100% | 100% |" in rows  # every seed agrees
    assert "| standing_30s | drift [m] | 0.017 | 0.013 | 0.019 | 0.017 (0.013-0.019) | 0.020 |" in rows
    assert "| tilt_recovery | success rate | 100% | 100% | 90% | 100% (90%-100%) | 94% |" in rows
    assert len(rows) == 2 + 3


def test_reports_of_different_sims_are_refused():
    other = report("s1", 0.01, 1.0)
    other["meta"] = {**META, "sim": "mjx"}
    with pytest.raises(ValueError, match="differ in sim"):
        seeds_table.table({"s0": report("s0", 0.01, 1.0), "s1": other}, "lqr")


def test_a_report_without_one_trained_controller_is_refused():
    two = report("s0", 0.01, 1.0)
    two["results"]["s9"] = two["results"]["s0"]
    with pytest.raises(ValueError, match="expected one trained controller"):
        seeds_table.table({"s0": two}, "lqr")


def test_cli_prints_the_table_and_a_missing_report_is_one_line_exit_2(tmp_path):
    for name in ("seed0", "seed1"):
        (tmp_path / name / "eval").mkdir(parents=True)
        (tmp_path / name / "eval" / "report.json").write_text(json.dumps(report(name, 0.01, 1.0)))
    run = [sys.executable, str(SCRIPT), str(tmp_path / "seed0"), str(tmp_path / "seed1")]
    out = subprocess.run(run, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "| standing_30s | drift [m] | 0.010 | 0.010 | 0.010 | 0.020 |" in out.stdout
    out = subprocess.run([*run, str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip().count("\n") == 0 and "no report" in out.stderr


def test_designs_share_one_report_each_a_column_of_median_and_range():
    combined = {"meta": META, "results": {}}
    for name, drift in [("a-s0", 0.010), ("a-s1", 0.014), ("b-s0", 0.03), ("b-s1", 0.03)]:
        combined["results"][name] = report(name, drift, 1.0)["results"][name]
    combined["results"]["lqr"] = report("x", 0, 0)["results"]["lqr"]
    combined["results"]["lqr-raw"] = report("x", 0, 0, lqr_drift=0.011)["results"]["lqr"]
    rows = seeds_table.design_table(combined, {"A": ["a-s0", "a-s1"], "B": ["b-s0", "b-s1"]})
    assert rows[0] == "| scenario | figure | A | B | lqr | lqr-raw |"
    assert "| standing_30s | drift [m] | 0.012 (0.010-0.014) | 0.030 | 0.020 | 0.011 |" in rows
    with pytest.raises(ValueError, match="no results for"):
        seeds_table.design_table(combined, {"A": ["a-s0", "a-s9"]})
    parts = [{"meta": META, "results": {k: v}} for k, v in combined["results"].items()]
    assert seeds_table.merged(parts)["results"] == combined["results"]  # one report per eval
    lqr_twice = {"meta": META, "results": {"lqr": combined["results"]["lqr"]}}
    assert seeds_table.merged([*parts, lqr_twice])["results"] == combined["results"]  # agreeing: one
    grown = {"meta": META, "results": {"lqr": {**combined["results"]["lqr"], "turn": {"success_rate": 1.0}}}}
    both = seeds_table.merged([*parts, grown])["results"]["lqr"]  # an older report lacks a newer scenario
    assert both == {**combined["results"]["lqr"], "turn": {"success_rate": 1.0}}
    other = {"meta": META, "results": {"lqr": combined["results"]["lqr-raw"]}}
    with pytest.raises(ValueError, match="differ between two reports"):
        seeds_table.merged([*parts, other])
    with pytest.raises(ValueError, match="differ in episodes"):
        seeds_table.merged([parts[0], {**parts[1], "meta": {**META, "episodes": 8}}])
