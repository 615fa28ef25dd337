"""One writer per run directory: an advisory lock (flock) on `<run>/.lock`.

    with lock.owning(run_path):   # LockError: held by another process, or the path is unwritable
        ...                       # create / resume the run and train it

The OS releases the lock when its holder exits, however it exits (kill -9 included), so a stale
`.lock` file never blocks anyone. `eval` holds its --out directory the same way; readers of a run
(eval, export) do not take the run's.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

LOCK = ".lock"


class LockError(Exception):
    """A run directory another process holds, or one that cannot be created or written (one line)."""


@contextlib.contextmanager
def owning(path: str | Path) -> Iterator[None]:
    """Hold the run directory `path` (made if missing) for the body; refuse at once if it is held.

    The lock file and any directories made for it are removed again on the way out, so a refused
    or failed start leaves the file system as it found it.
    """
    path = Path(path)
    made = _make_dirs(path)
    try:
        fd = _acquire(path)
    except BaseException:
        _remove_empty(made)
        raise
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path / LOCK)  # still held here, so no other process can have locked this file
        os.close(fd)
        _remove_empty(made)


def _make_dirs(path: Path) -> list[Path]:
    """Create `path` and its missing parents; the ones made, deepest first."""
    if path.exists() and not path.is_dir():
        raise LockError(f"{path} is a file, not a run directory")
    made = [p for p in (path, *path.parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        _remove_empty(made)
        raise LockError(f"{path}: cannot create the run directory ({e.strerror or e})") from None
    return made


def _acquire(path: Path) -> int:
    """An open descriptor of `path/.lock`, flock-ed exclusively, with this process's pid in it."""
    lock = path / LOCK
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise LockError(f"{path}: cannot write to the run directory ({e.strerror or e})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise LockError(
                f"{path} is in use by another twowheel process (pid {holder}); "
                "wait for it to finish or stop it"
            ) from None
        # The holder before us unlinks the file on release: if it did so between our open and our
        # flock, we hold a file nobody else will open; lock the one that is there now instead.
        try:
            current = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _remove_empty(dirs: list[Path]) -> None:
    for d in dirs:
        with contextlib.suppress(OSError):
            d.rmdir()  # only if still empty: a run that started keeps its directory
