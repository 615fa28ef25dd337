"""train/runs/atomic.py: a reader sees the old file or the new one, with a plain write's permissions."""

import os
import stat

import pytest

from twowheel.train.runs import atomic


def test_atomic_writes_keep_plain_permissions_and_leave_nothing_on_failure(tmp_path):
    """A new file gets a plain write's mode (not mkstemp's 0600), a replaced one keeps its own."""
    new = tmp_path / "new.txt"
    atomic.write(new, "a")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(new.stat().st_mode) == 0o666 & ~mask
    os.chmod(new, 0o640)
    atomic.write(new, b"b")
    assert new.read_text() == "b" and stat.S_IMODE(new.stat().st_mode) == 0o640
    with pytest.raises(RuntimeError), atomic.replacing(new) as tmp:
        tmp.write_text("torn")
        raise RuntimeError("writer failed")
    assert new.read_text() == "b" and sorted(p.name for p in tmp_path.iterdir()) == ["new.txt"]
