"""Atomic file replacement: a reader sees the old file or the new one, never a torn write."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside `path`; on a clean exit it is fsynced and renamed over `path`, else removed.

    For writers that want a file name (torch.export.save, savefig) as much as for plain bytes.
    """
    path = Path(path)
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
