"""The run directory (`checkpoints/<run>/`): resolved config, atomic checkpoints, metrics, curve.

    run = RunDir.create(path, cfg, resume=args.resume)     # RunDirError: refuses to clobber a run
    ckpt = run.resume_from                                  # resume from here (None: a new run)
    metrics = run.metrics()                                 # on resume, cut after ckpt.step
    run.save_checkpoint(step, payload_bytes, {"obs_layout": ..., "action_size": 2, "model_sha256": ...})
    metrics.log(step, {"reward": r, "reward/alive": a})
    plot_curves(run.path)                                   # train/runs/metrics.py

    meta, payload = RunDir.open(path).load_checkpoint(expected={"obs_layout": ..., "model_sha256": ...})

Layout:
    config.yaml            the fully resolved config (`twowheel train config.yaml` reruns it)
    ckpt/<step:012d>/      payload.bin (the trainer's bytes) + meta.json (sizes, sha256, layout)
    metrics.jsonl          one JSON object per log step: step (env steps), wall_time, reward, ...
    training_curve.png     reward and each reward/<term> against env steps
    policy.pt2, eval/      the exported policy and the eval report, written at the end
    .lock                  while a process trains the run (train/runs/lock.py)
    mujoco.log             C MuJoCo's warnings while it trains, if any (eval/mujoco.log: the eval's)

A checkpoint is written to `ckpt/.tmp-XXXX/`, fsynced, then renamed into place, so a crash leaves
either a complete checkpoint or a temp dir that is ignored. Complete means its payload matches the
sha256 in its meta.json; any other step dir is skipped, and `scan()` says why. Nothing here imports
torch or jax.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from ...envs import robot, task
from ..config import LENGTH_KEYS, Config, ConfigError, dump_config, load_config, registry
from . import atomic
from .lock import LOCK
from .metrics import CURVE, METRICS, MetricsLog, jsonable

CONFIG = "config.yaml"
CKPT = "ckpt"
META = "meta.json"
PAYLOAD = "payload.bin"
_RESERVED = ("step", "saved_at", "payload_size", "payload_sha256")
LAYOUT_DIRS = (CKPT, "tensorboard", "eval")  # the folders a run makes


class RunDirError(Exception):
    """A run directory that can't be used as asked (exists, mismatched, damaged); one-line message."""


@dataclass(frozen=True)
class Checkpoint:
    """One complete checkpoint directory and its meta.json."""

    path: Path
    step: int
    meta: dict


@dataclass(frozen=True)
class Skipped:
    """A step dir under ckpt/ that is not a complete checkpoint, and why."""

    path: Path
    step: int
    why: str


def is_run_dir(path: str | Path) -> bool:
    """Whether `path` holds a run (a config.yaml)."""
    return (Path(path) / CONFIG).is_file()


def default_run_dir(
    config_path: str | Path, root: str | Path = "checkpoints", now: datetime | None = None
) -> Path:
    """`<root>/<config stem>-<YYYYmmdd-HHMMSS>`, with -2, -3, ... if that name is taken."""
    base = Path(root) / f"{Path(config_path).stem}-{(now or datetime.now()):%Y%m%d-%H%M%S}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def latest_run_dir(config_path: str | Path, root: str | Path = "checkpoints") -> Path | None:
    """The newest run made from this config's default names (`<root>/<stem>-<time>`), or None."""
    stem = Path(config_path).stem
    runs = [p for p in Path(root).glob(f"{stem}-*") if is_run_dir(p) and _stamp(p.name, stem) is not None]
    return max(runs, key=lambda p: _stamp(p.name, stem), default=None)


def _stamp(name: str, stem: str) -> tuple[str, int] | None:
    """(time stamp, collision number) of a default run name, for ordering; None if not one."""
    m = re.fullmatch(r"(\d{8}-\d{6})(?:-(\d+))?", name[len(stem) + 1 :])
    return (m.group(1), int(m.group(2) or 1)) if m else None


class RunDir:
    """A run directory: its resolved config, atomic checkpoints, metrics and policy file.

    `create` makes one (RunDirError if it holds a run and `resume` is off, or another config's
    run), `open` opens one; checkpoints are written atomically and the newest `keep` kept; the
    module docstring shows the calls and the layout.
    """

    def __init__(self, path: str | Path, config: Config, keep: int = 3):
        self.path = Path(path)
        self.config = config
        self.keep = keep  # complete checkpoints kept, newest first
        self.resumed = False  # set by create(resume=True)
        self.resume_from: Checkpoint | None = None  # the checkpoint a resumed run continues from
        self.skipped: list[Skipped] = []  # damaged checkpoints newer than resume_from
        self.config_path = self.path / CONFIG
        self.ckpt_dir = self.path / CKPT
        self.metrics_path = self.path / METRICS
        self.curve_path = self.path / CURVE
        self.policy_path = self.path / "policy.pt2"
        self.eval_dir = self.path / "eval"

    @classmethod
    def create(cls, path: str | Path, cfg: Config, resume: bool = False, keep: int = 3) -> RunDir:
        """Start a new run in `path`, or with `resume` continue the run there (same config but length)."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise RunDirError(f"{path} is a file, not a run directory")
        if not resume:
            if is_run_dir(path):
                raise RunDirError(
                    f"{path} already holds a run; "
                    "pass --resume to continue it or --run-dir to start a new one"
                )
            if path.exists() and any(not _leftover(p) for p in path.iterdir()):
                raise RunDirError(
                    f"{path} is not empty and holds no run ({CONFIG}); refusing to write into it"
                )
            made = not (path / CKPT).exists()
            try:
                (path / CKPT).mkdir(parents=True, exist_ok=True)
                atomic.write(
                    path / CONFIG, dump_config(cfg)
                )  # a full disk: DiskFull, and the run dir as it was
            except BaseException:
                if made:
                    shutil.rmtree(path / CKPT, ignore_errors=True)
                raise
            return cls(path, cfg, keep)
        if not is_run_dir(path):
            raise RunDirError(f"{path} holds no run to resume (no {CONFIG}); drop --resume to start one")
        old = _load_run_config(path)
        key = _first_difference(old.to_dict(), cfg.to_dict(), skip=LENGTH_KEYS)
        if key is not None:
            was, now = _show(_get(old.to_dict(), key)), _show(_get(cfg.to_dict(), key))
            raise RunDirError(
                f"{path}: --resume needs the run's own config, but {key} is {was} in {path / CONFIG} "
                f"and {now} now (only the training length may change)"
            )
        run = cls(path, cfg, keep)
        complete, skipped = run.scan()
        if not complete:  # refused before anything is written: the run's history stays as it is
            found = (
                f"every checkpoint is damaged: {describe_skipped(skipped)}" if skipped else "none was written"
            )
            raise RunDirError(
                f"{path}: no usable checkpoint to resume from ({found}); nothing was changed; "
                "to train again from step 0, use a new --run-dir"
            )
        if old.timesteps != cfg.timesteps:
            atomic.write(path / CONFIG, dump_config(cfg))
        run._remove_temps()
        run.resumed, run.resume_from = True, complete[-1]
        run.skipped = [s for s in skipped if s.step > complete[-1].step]
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDir:
        """An existing run, for eval and export."""
        path = Path(path)
        if not is_run_dir(path):
            raise RunDirError(f"{path} is not a run directory (no {CONFIG})")
        return cls(path, _load_run_config(path))

    # --- checkpoints ---

    def save_checkpoint(self, step: int, payload: bytes, meta: Mapping[str, Any] | None = None) -> Checkpoint:
        """Write `payload` (the trainer's bytes) and its meta atomically as ckpt/<step>; keep the newest N."""
        if not isinstance(payload, bytes | bytearray | memoryview):
            raise TypeError(f"payload must be bytes, got {type(payload).__name__}")
        meta = dict(meta or {})
        if clash := [k for k in _RESERVED if k in meta]:
            raise ValueError(f"meta keys {clash} are written by save_checkpoint")
        payload = bytes(payload)
        meta = {
            "step": int(step),
            "saved_at": time.time(),  # unix time of the save
            "payload_size": len(payload),
            "payload_sha256": hashlib.sha256(payload).hexdigest(),
            **meta,
        }
        final = self.ckpt_dir / f"{int(step):012d}"
        with atomic.naming(final):  # a full disk: DiskFull names this one; the older ones stay whole
            self.ckpt_dir.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=self.ckpt_dir))
            try:
                atomic.write_synced(tmp / PAYLOAD, payload)  # payload first: meta.json marks it complete
                atomic.write_synced(tmp / META, json.dumps(meta, indent=1, default=jsonable).encode())
                atomic.fsync_dir(tmp)
                if final.exists():  # the same step again (e.g. after a resume): swap, then drop the old one
                    old = Path(tempfile.mkdtemp(prefix=".tmp-old-", dir=self.ckpt_dir))
                    os.replace(final, old / "ckpt")
                    os.replace(tmp, final)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(tmp, final)
                atomic.fsync_dir(self.ckpt_dir)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        self._prune()
        return Checkpoint(final, int(step), meta)

    def scan(self) -> tuple[list[Checkpoint], list[Skipped]]:
        """(complete checkpoints, the step dirs skipped and why), each oldest first."""
        complete, skipped = [], []
        dirs = sorted(self.ckpt_dir.iterdir()) if self.ckpt_dir.is_dir() else []
        for d in dirs:
            if d.is_dir() and d.name.isdigit():
                found = _complete(d)
                (complete if isinstance(found, Checkpoint) else skipped).append(found)
        return sorted(complete, key=lambda c: c.step), skipped

    def checkpoints(self) -> list[Checkpoint]:
        """Complete checkpoints, oldest first (partial, truncated and damaged ones are skipped)."""
        return self.scan()[0]

    def latest_checkpoint(self) -> Checkpoint | None:
        """The newest complete checkpoint, or None."""
        complete = self.checkpoints()
        return complete[-1] if complete else None

    def load_checkpoint(
        self, ckpt: Checkpoint | str | Path | None = None, expected: Mapping[str, Any] | None = None
    ) -> tuple[dict, bytes]:
        """(meta, payload) of `ckpt` (default: the newest complete one); see `load_checkpoint`."""
        if ckpt is None:
            ckpt = self.latest_checkpoint()
            if ckpt is None:
                raise RunDirError(f"{self.path} holds no complete checkpoint")
        return load_checkpoint(ckpt, expected)

    def _prune(self) -> None:
        complete = self.checkpoints()
        for c in complete[: max(len(complete) - self.keep, 0)]:
            shutil.rmtree(c.path, ignore_errors=True)
        newest = complete[-1].step if complete else -1
        kept = {c.path.name for c in complete}
        for d in self.ckpt_dir.iterdir():  # step dirs that never completed, older than the newest
            if d.is_dir() and d.name.isdigit() and d.name not in kept and int(d.name) < newest:
                shutil.rmtree(d, ignore_errors=True)
        self._remove_temps()

    def _remove_temps(self) -> None:
        for d in self.ckpt_dir.glob(".tmp-*"):
            shutil.rmtree(d, ignore_errors=True)

    # --- metrics ---

    def metrics(self) -> MetricsLog:
        """The metrics log; a resumed run cuts the lines past the checkpoint it continues from."""
        return MetricsLog(self.metrics_path, self.resume_from.step if self.resume_from else None)


def load_checkpoint(
    ckpt: Checkpoint | str | Path, expected: Mapping[str, Any] | None = None
) -> tuple[dict, bytes]:
    """(meta, payload) of one checkpoint dir, verified: size and sha256 match meta, and every key of
    `expected` (obs layout, model hash, ...) equals meta's. Otherwise RunDirError, one line."""
    path = Path(ckpt.path if isinstance(ckpt, Checkpoint) else ckpt)
    meta = _read_meta(path)
    if meta is None:
        raise RunDirError(f"{path}: damaged checkpoint: {META} is missing or unreadable")
    try:
        payload = (path / PAYLOAD).read_bytes()
    except OSError:
        raise RunDirError(f"{path}: damaged checkpoint: {PAYLOAD} is missing or unreadable") from None
    if len(payload) != meta.get("payload_size"):
        raise RunDirError(
            f"{path}: damaged checkpoint: {PAYLOAD} has {len(payload)} bytes, {META} says "
            f"{meta.get('payload_size')} (truncated?)"
        )
    if hashlib.sha256(payload).hexdigest() != meta.get("payload_sha256"):
        raise RunDirError(f"{path}: damaged checkpoint: {PAYLOAD} does not match the sha256 in {META}")
    for key, want in (expected or {}).items():
        have = meta.get(key)
        if _normal(have) != _normal(want):
            raise RunDirError(
                f"{path}: checkpoint {key} is {_show(have)} but this env has {_show(want)} "
                "(trained on another robot model or observation layout?)"
            )
    return meta, payload


def _complete(d: Path) -> Checkpoint | Skipped:
    """The checkpoint in `d` if its meta.json parses and the payload matches its size and sha256."""
    meta = _read_meta(d)
    if meta is None or not isinstance(meta.get("step"), int):
        return Skipped(d, int(d.name), f"{META} is missing or unreadable")
    try:
        payload = (d / PAYLOAD).read_bytes()
    except OSError:
        return Skipped(d, int(d.name), f"{PAYLOAD} is missing or unreadable")
    if len(payload) != meta.get("payload_size"):
        return Skipped(d, meta["step"], f"{PAYLOAD} is truncated")
    if hashlib.sha256(payload).hexdigest() != meta.get("payload_sha256"):
        return Skipped(d, meta["step"], f"{PAYLOAD} does not match the sha256 in {META}")
    return Checkpoint(d, meta["step"], meta)


def _leftover(p: Path) -> bool:
    """Whether `p`, in a directory that holds no run, is what a start that failed may leave: the
    lock, or one of the layout's folders, empty. Such a directory counts as empty."""
    return p.name == LOCK or (p.name in LAYOUT_DIRS and p.is_dir() and not any(p.iterdir()))


def describe_skipped(skipped: list[Skipped]) -> str:
    """The skipped step dirs in one line: `000000000512 (payload.bin is truncated), ...`."""
    return ", ".join(f"{s.path.name} ({s.why})" for s in skipped)


def _read_meta(d: Path) -> dict | None:
    try:
        meta = json.loads((d / META).read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _load_run_config(path: Path) -> Config:
    try:
        return load_config(path / CONFIG)
    except ConfigError as e:
        raise RunDirError(str(e)) from None


def _first_difference(a: dict, b: dict, skip: tuple[str, ...] = (), prefix: str = "") -> str | None:
    """The first dotted key whose value differs between two nested dicts (keys in `skip` ignored)."""
    missing = object()
    for key in list(a) + [k for k in b if k not in a]:
        dotted = f"{prefix}{key}"
        if dotted in skip:
            continue
        va, vb = a.get(key, missing), b.get(key, missing)
        if isinstance(va, dict) and isinstance(vb, dict):
            found = _first_difference(va, vb, skip, dotted + ".")
            if found is not None:
                return found
        elif va != vb:
            return dotted
    return None


def _get(d: dict, dotted: str) -> Any:
    for part in dotted.split("."):
        d = d.get(part) if isinstance(d, dict) else None
    return d


def _show(value: Any) -> str:
    text = json.dumps(value, default=jsonable)
    return text if len(text) <= 80 else text[:77] + "..."


def _normal(value: Any) -> Any:
    """JSON's view of a value (tuples as lists), so a dict from meta.json compares with a live one."""
    return json.loads(json.dumps(value, default=jsonable))


def checkpoint_meta(cfg: Config) -> dict:
    """What a checkpoint must match to be resumed, evaluated or exported (robot + interface)."""
    return {
        "format": registry.algo(cfg.algo).checkpoint_format,
        "task": cfg.task,
        "obs_layout": [list(f) for f in task.OBS_FIELDS],
        "obs_size": task.OBS_SIZE,
        "action_size": len(task.ACTIONS),
        "ctrl_dt": cfg.env.ctrl_dt,
        "model_sha256": robot.physics_sha256(),
    }
