"""Run a benchmark and record its rows in BENCHMARKS.md, with the card, versions, date and command.

    python scripts/bench_record.py [--file BENCHMARKS.md] -- COMMAND [ARG ...]
    e.g. python scripts/bench_record.py -- python scripts/bench_mjx.py 4096 32768

The command's output passes through. Every `| metric | value | unit |` row it prints (the bench
scripts' format; a snake_case metric first) replaces the row of that metric in the file's first
table, or is added at the table's end; other rows stay as they are. Nothing is written when the
command fails (its exit status is returned) or prints no such row.
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from twowheel.train.runs import atomic

ROW = re.compile(r"^\|\s*([a-z][a-z0-9_]*)\s*\|([^|]*)\|([^|]*)\|\s*$")


def benchmark_rows(text: str) -> dict[str, tuple[str, str]]:
    """metric -> (value, unit) of every three-column row with a snake_case metric in `text`."""
    rows = {}
    for line in text.splitlines():
        m = ROW.match(line.strip())
        if m and m.group(1) != "metric":
            value = m.group(2).strip()
            if re.fullmatch(r"[\d,.]+", value):  # 1,069,106 as the table writes it: 1069106
                value = value.replace(",", "")
            rows[m.group(1)] = (value, m.group(3).strip())
    return rows


def card() -> str:
    """The accelerator the bench ran on, with the versions that matter, as the table's card column."""
    import brax
    import jax
    import mujoco

    versions = f"jax {jax.__version__}, brax {brax.__version__}, mujoco {mujoco.__version__}"
    dev = jax.devices()[0]
    if dev.platform == "gpu":
        return f"GPU: {dev.device_kind} ({versions})"
    return f"CPU: {_cpu_model()}, {os.cpu_count()} cores ({versions})"


def _cpu_model() -> str:
    """The processor's name from /proc/cpuinfo (Linux), else 'unknown'."""
    info = Path("/proc/cpuinfo")
    for line in info.read_text().splitlines() if info.exists() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def upsert(table_text: str, rows: dict[str, tuple[str, str]], card_: str, date: str, command: str) -> str:
    """`table_text` (a BENCHMARKS.md) with `rows` in its first `| metric |` table."""
    command = command.replace("|", "\\|")  # a pipe inside a cell would split it
    lines = table_text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| metric |"))
    end = next((i for i in range(start + 2, len(lines)) if not lines[i].startswith("|")), len(lines))
    pending = dict(rows)
    for i in range(start + 2, end):
        name = lines[i].split("|")[1].strip()
        if name in pending:
            value, unit = pending.pop(name)
            lines[i] = f"| {name} | {value} | {unit} | {card_} | {date} | `{command}` |"
    added = [f"| {n} | {v} | {u} | {card_} | {date} | `{command}` |" for n, (v, u) in pending.items()]
    lines[end:end] = added
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", type=Path, default=Path(__file__).resolve().parents[1] / "BENCHMARKS.md")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="the benchmark, after --")
    args = ap.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        print("bench_record: no command given (put it after --)", file=sys.stderr)
        return 2
    if not args.file.is_file() or "\n| metric |" not in "\n" + args.file.read_text():
        print(f"bench_record: {args.file}: no such file, or no `| metric | ...` table in it", file=sys.stderr)
        return 2
    proc = subprocess.run(command, stdout=subprocess.PIPE, text=True)
    sys.stdout.write(proc.stdout)
    rows = benchmark_rows(proc.stdout)
    if proc.returncode != 0 or not rows:
        print(f"bench_record: nothing recorded (exit {proc.returncode}, {len(rows)} rows)", file=sys.stderr)
        return proc.returncode or 1
    text = upsert(args.file.read_text(), rows, card(), datetime.date.today().isoformat(), shlex.join(command))
    atomic.write(args.file, text)  # an interrupted write leaves the old table
    print(f"bench_record: {len(rows)} rows -> {args.file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
