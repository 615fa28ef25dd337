"""Atomic file replacement: a reader sees the old file or the new one, never a torn write.

A write that finds the disk full (ENOSPC, or EDQUOT: the user's quota) raises DiskFull, one line
naming the file and the file system it is on; the file it would have replaced stays as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

FULL = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is used up"}


class DiskFull(Exception):
    """A write that found no space left; the message names the path and its file system (one line)."""


def disk_full(error: OSError, path: str | Path | None) -> DiskFull | None:
    """The DiskFull of an OSError that says ENOSPC or EDQUOT, writing `path`; None for any other."""
    if error.errno not in FULL:
        return None
    if path is None:
        return DiskFull(f"cannot write: {FULL[error.errno]} ({error.strerror})")
    mount = Path(os.path.abspath(path))
    while not os.path.ismount(mount) and mount != mount.parent:
        mount = mount.parent
    return DiskFull(f"{path}: cannot write: {FULL[error.errno]} on {mount} ({error.strerror})")


@contextlib.contextmanager
def naming(path: str | Path) -> Iterator[None]:
    """Raise DiskFull naming `path` for a full disk met in the body; other errors pass as they are."""
    try:
        yield
    except OSError as e:
        if (full := disk_full(e, path)) is not None:
            raise full from None
        raise


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside `path`; on a clean exit it is fsynced and renamed over `path`, else removed.

    For writers that want a file name (torch.export.save, savefig) as much as for plain bytes.
    """
    path = Path(path)
    with naming(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        tmp = Path(name)
        try:
            yield tmp
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.chmod(tmp, _mode_for(path))  # mkstemp makes 0600; the file should read as a plain write's
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


def write_synced(path: Path, data: bytes) -> None:
    """Write `data` to a new file at `path` and fsync it (no rename: for a directory renamed whole)."""
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def fsync_dir(path: Path) -> None:
    """fsync a directory, so the names in it last; quietly skipped where the file system can't."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems can't fsync a directory
        pass
    finally:
        os.close(fd)


def _mode_for(path: Path) -> int:
    """The replaced file's permissions, or those a plain open() would give a new file (0666 - umask)."""
    return path.stat().st_mode & 0o7777 if path.exists() else 0o666 & ~_UMASK


def _umask() -> int:
    """The process umask; read once at import, since reading it means setting it for a moment."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _umask()


def write(path: str | Path, data: str | bytes) -> None:
    """Replace `path` with `data` atomically (text is written as UTF-8)."""
    with replacing(path) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
