"""Why a run stops early: SIGINT/SIGTERM (checkpoint at the next safe point) or diverged parameters."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterable

import numpy as np

_requested = threading.Event()


class Interrupted(Exception):
    """Raised by a trainer's checkpoint hook once a stop was requested and the checkpoint is written."""


class Diverged(Exception):
    """Raised by a trainer's checkpoint hook when the parameters hold NaN or Inf (nothing is saved)."""


def check_finite(arrays: Iterable[np.ndarray], step: int) -> None:
    """Raise Diverged unless every parameter array is finite: a NaN checkpoint must never land."""
    bad = sum(int((~np.isfinite(np.asarray(a, np.float64))).sum()) for a in arrays)
    if bad:
        raise Diverged(f"{bad} non-finite parameter values at env step {step:,d} (training diverged)")


def requested() -> bool:
    """True once SIGINT or SIGTERM arrived while `handling()` was active."""
    return _requested.is_set()


@contextlib.contextmanager
def handling():
    """Turn SIGINT/SIGTERM into a stop request for the duration (a second SIGINT still kills)."""
    _requested.clear()

    def on_signal(signum, frame):
        if _requested.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        _requested.set()
        print(
            f"\n[train] {signal.Signals(signum).name}: checkpointing at the next safe point, then stopping",
            flush=True,
        )

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
