"""Stop requests (SIGINT, SIGTERM): trainers checkpoint at their next safe point and return."""

from __future__ import annotations

import contextlib
import signal
import threading

_requested = threading.Event()


class Interrupted(Exception):
    """Raised by a trainer's checkpoint hook once a stop was requested and the checkpoint is written."""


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
