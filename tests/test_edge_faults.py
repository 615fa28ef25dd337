"""Faults at the edges (issue 49): each one line of ours and exit 2 (or a clean finish), nothing lost."""

from __future__ import annotations

from pathlib import Path

import pytest

from twowheel.train import cli


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    return lines[0]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_an_output_the_os_refuses_names_what_it_refused(capsys, monkeypatch):
    from twowheel.train import controllers

    monkeypatch.setattr(controllers, "load", lambda arg: pytest.fail("work started"))
    assert cli.main(["export", "lqr", "--out", "/proc/x.pt2"]) == 2
    line = _one_line(capsys)
    assert line == "twowheel export: --out /proc/x.pt2: cannot create /proc/x.pt2: No such file or directory"
    assert cli.main(["eval", "lqr", "--out", "/proc/report"]) == 2
    assert _one_line(capsys).endswith("cannot create /proc/report: No such file or directory")
