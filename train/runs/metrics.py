"""A run's metrics.jsonl (one JSON object per log step) and its training curve.

    records = read_metrics(run_dir)                       # torn or undecodable lines are left out
    with MetricsLog(path, resume_step=512) as log:        # a resume cuts the file after step 512
        print(log.dropped)                                # what the cut removed, or None
        log.log(640, {"reward": r, "reward/alive": a})
    plot_curves(run_dir)

Lines are only ever appended, and a resume cuts the file in place (truncate) after the last line a
kept checkpoint covers: the bytes of those lines are never rewritten.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import atomic

METRICS = "metrics.jsonl"
CURVE = "training_curve.png"
# The longest a long job stays silent: training heartbeats and eval rollouts print a line at least
# this often, so a user can tell slow from stuck.
HEARTBEAT_S = 20.0


@dataclass(frozen=True)
class Line:
    """One line of metrics.jsonl: its record (None if unreadable) and the byte offset past it."""

    record: dict | None
    end: int


def scan_metrics(path: str | Path) -> list[Line]:
    """Every line of a metrics.jsonl (a run dir or the file); a missing file has none."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return []
    lines, end = [], 0
    for raw in data.splitlines(keepends=True):
        end += len(raw)
        lines.append(Line(_record(raw), end))
    return lines


def _record(raw: bytes) -> dict | None:
    """The record on one line, or None: torn (no newline), not UTF-8, not JSON, or without a step."""
    if not raw.endswith(b"\n"):
        return None
    try:
        rec = json.loads(raw.decode("utf-8"))
    except ValueError:  # UnicodeDecodeError and JSONDecodeError both
        return None
    return rec if isinstance(rec, dict) and isinstance(rec.get("step"), int | float) else None


def read_metrics(path: str | Path) -> list[dict]:
    """The readable records of a metrics.jsonl (a run dir or the file), in file order."""
    return [line.record for line in scan_metrics(path) if line.record is not None]


def jsonable(value: Any) -> Any:
    """numpy / jax scalars and arrays as plain Python numbers and lists."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


class MetricsLog:
    """Appends one JSON object per line to metrics.jsonl, flushed and fsynced line by line."""

    def __init__(self, path: str | Path, resume_step: int | None = None):
        """Open for appending, first cutting the file after its last readable line (at or before
        `resume_step`, if given); `dropped` says what the cut removed (None: nothing)."""
        self.path = Path(path)
        lines = scan_metrics(self.path)
        kept = [
            line
            for line in lines
            if line.record is not None and (resume_step is None or line.record["step"] <= resume_step)
        ]
        cut = kept[-1].end if kept else 0
        self.dropped = _describe_cut(lines, cut, resume_step)
        if lines and lines[-1].end > cut:
            os.truncate(self.path, cut)
        last_wall = kept[-1].record.get("wall_time") if kept else None
        self._wall_offset = float(last_wall) if isinstance(last_wall, int | float) else 0.0
        self._t0 = time.monotonic()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed by close()

    def log(self, step: int, values: Mapping[str, Any] = (), **more: Any) -> dict:
        """Append {step, wall_time, **values}; wall_time continues across resumes. Returns the record."""
        record = {"step": int(step), "wall_time": round(self._wall_offset + time.monotonic() - self._t0, 3)}
        for key, value in {**dict(values), **more}.items():
            record[key] = jsonable(value) if hasattr(value, "item") or hasattr(value, "tolist") else value
        with atomic.naming(self.path):  # a full disk: DiskFull; a torn last line is cut on resume
            self._file.write(json.dumps(record) + "\n")
            self._file.flush()
            os.fsync(self._file.fileno())
        return record

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> MetricsLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _describe_cut(lines: list[Line], cut: int, resume_step: int | None) -> str | None:
    """What cutting the file at byte `cut` drops, in words, or None if nothing."""
    dropped = [line for line in lines if line.end > cut]
    if not dropped:
        return None
    later = sum(line.record is not None for line in dropped)
    unreadable = len(dropped) - later
    size = dropped[-1].end - cut
    parts = [f"{later} line{'s' * (later != 1)} past step {resume_step:,d}"] if later else []
    if unreadable:
        parts.append(f"{unreadable} unreadable line{'s' * (unreadable != 1)} (torn or not UTF-8 JSON)")
    return f"dropped {' and '.join(parts)}: {size:,d} bytes at the end"


def plot_curves(run_dir: str | Path) -> Path | None:
    """Write training_curve.png: reward and each reward/<term> against env steps, in a grid.

    Returns the PNG's path, or None when metrics.jsonl has no reward yet."""
    # lazy: matplotlib loads where the curve is drawn
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    run_dir = Path(run_dir)
    records = read_metrics(run_dir)
    seen = {k for r in records for k in r}
    keys = [k for k in ["reward", *sorted(k for k in seen if k.startswith("reward/"))] if k in seen]
    if not keys:
        return None
    cols = math.ceil(math.sqrt(len(keys)))
    rows = math.ceil(len(keys) / cols)
    fig = Figure(figsize=(4.0 * cols, 2.8 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    for i, key in enumerate(keys):
        ax = fig.add_subplot(rows, cols, i + 1)
        points = [(r["step"], r[key]) for r in records if isinstance(r.get(key), int | float)]
        if points:
            ax.plot(*zip(*points), lw=1.5 if key == "reward" else 1.0)
        ax.set_title(key, fontsize=10)
        ax.set_xlabel("env steps", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    out = run_dir / CURVE
    with atomic.replacing(out) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return out
