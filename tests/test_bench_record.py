"""scripts/bench_record.py: a bench's rows land in BENCHMARKS.md's table, replacing their old rows."""

import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "bench_record.py"
_spec = importlib.util.spec_from_file_location("bench_record", SCRIPT)
bench_record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_record)

TABLE = """# Benchmarks

| metric | value | unit | card | date | command |
| --- | --- | --- | --- | --- | --- |
| kept_metric | 1 | s | CPU | 2026-01-01 | `old` |
| mjx_raw_steps_per_s_b256 | 10 | physics steps/s | CPU | 2026-01-01 | `old` |

Notes
| not_the_table | 3 | s |
"""
BENCH = "| mjx_raw_steps_per_s_b256 | 55,715 | physics steps/s |\n| 8,192 | 64.6 | 1.000 | no |\nprose\n"


def test_rows_are_the_three_column_snake_case_ones():
    rows = bench_record.benchmark_rows(BENCH + "| metric | value | unit |\n| new_one | not reached | s |\n")
    assert rows == {"mjx_raw_steps_per_s_b256": ("55715", "physics steps/s"), "new_one": ("not reached", "s")}


def test_upsert_replaces_its_rows_and_appends_new_ones_to_the_first_table():
    rows = {"mjx_raw_steps_per_s_b256": ("55715", "physics steps/s"), "new_one": ("2", "s")}
    out = bench_record.upsert(TABLE, rows, "GPU: X", "2026-12-13", "python a.py | tee b").splitlines()
    new = "| GPU: X | 2026-12-13 | `python a.py \\| tee b` |"
    assert out[4] == "| kept_metric | 1 | s | CPU | 2026-01-01 | `old` |"
    assert out[5] == "| mjx_raw_steps_per_s_b256 | 55715 | physics steps/s " + new
    assert out[6] == "| new_one | 2 | s " + new
    assert out[7:] == TABLE.splitlines()[6:]  # the notes, untouched


def _record(tmp_path: Path, code: str, table: str = TABLE) -> tuple[subprocess.CompletedProcess, str]:
    path = tmp_path / "BENCHMARKS.md"
    path.write_text(table)
    cmd = [sys.executable, str(SCRIPT), "--file", str(path), "--", sys.executable, "-c", code]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    return proc, path.read_text()


def test_a_run_records_its_rows_with_card_and_command(tmp_path):
    proc, text = _record(tmp_path, f"print({BENCH!r})")
    assert proc.returncode == 0, proc.stderr
    assert "55,715" in proc.stdout  # the bench's output passes through
    row = next(ln for ln in text.splitlines() if ln.startswith("| mjx_raw_steps_per_s_b256 |"))
    assert row.startswith("| mjx_raw_steps_per_s_b256 | 55715 | physics steps/s | CPU: ")
    assert "jax " in row and "mujoco " in row and "-c " in row


def test_a_failed_bench_writes_nothing(tmp_path):
    proc, text = _record(tmp_path, f"print({BENCH!r}); raise SystemExit(3)")
    assert proc.returncode == 3
    assert text == TABLE


def test_a_file_without_the_table_is_one_line_exit_2(tmp_path):
    proc, text = _record(tmp_path, f"print({BENCH!r})", table="# no table here\n")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("bench_record: ")
    assert "Traceback" not in proc.stderr and text == "# no table here\n"
