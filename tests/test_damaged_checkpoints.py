"""A damaged run directory: resume, eval and export take the newest complete checkpoint and say so;
with none usable, resume refuses and leaves every byte as it was; a junk metrics tail is dropped."""

import shutil
from pathlib import Path

import pytest
from tiny import SB3_CHECKPOINTED

from twowheel.train import cli, launch
from twowheel.train.runs.metrics import read_metrics

ROOT = Path(__file__).resolve().parents[1]
SHA = "payload.bin does not match the sha256 in meta.json"


@pytest.fixture
def run(sb3_run, tmp_path):
    """A copy of conftest.py's sb3_run (tiny.SB3_CHECKPOINTED: 3 checkpoints kept), to damage."""
    copy = tmp_path / "run"
    shutil.copytree(sb3_run, copy)
    return copy


@pytest.fixture
def no_finish(monkeypatch):
    """Resumes here test the start of a run, not the final export and eval (tests/test_cli_train.py)."""
    monkeypatch.setattr(launch, "finish", lambda run, result: None)


def flip_byte(ckpt: Path) -> None:
    payload = ckpt / "payload.bin"
    data = bytearray(payload.read_bytes())
    data[len(data) // 2] ^= 0x01
    payload.write_bytes(bytes(data))


def steps(run: Path) -> list[int]:
    return sorted(int(p.name) for p in (run / "ckpt").iterdir())


def resume(run: Path, total: int) -> int:
    args = [*SB3_CHECKPOINTED, f"train.total_timesteps={total}"]
    return cli.main(["train", "configs/balance_sb3.yaml", *args, "--run-dir", str(run), "--resume"])


def snapshot(run: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


def test_resume_refuses_when_every_checkpoint_is_damaged_and_touches_nothing(run, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    for ckpt in (run / "ckpt").iterdir():
        flip_byte(ckpt)
    before = snapshot(run)
    assert len(read_metrics(run)) == 4
    assert resume(run, 1024) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "no usable checkpoint" in lines[0] and "new --run-dir" in lines[0], lines
    assert all(f"{s:012d} ({SHA})" in lines[0] for s in steps(run))
    assert snapshot(run) == before  # metrics.jsonl and ckpt/ byte for byte, and nothing added


def test_newest_damaged_resume_continues_from_the_one_before(run, capsys, monkeypatch, no_finish):
    monkeypatch.chdir(ROOT)
    newest, previous = steps(run)[-1], steps(run)[-2]
    flip_byte(run / "ckpt" / f"{newest:012d}")
    assert resume(run, newest + 128) == 0
    out, err = capsys.readouterr()
    assert f"from step {previous:,d}" in out
    assert f"skipped damaged checkpoints: {newest:012d} ({SHA})" in err
    assert steps(run)[-1] == newest + 128  # it trained on, and replaced the damaged one on the way
    assert [r["step"] for r in read_metrics(run)] == [128, 256, 384, 512, 640]


def test_newest_damaged_eval_and_export_use_the_one_before(run, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    newest, previous = steps(run)[-1], steps(run)[-2]
    flip_byte(run / "ckpt" / f"{newest:012d}")
    note = f"skipped damaged checkpoints {newest:012d} ({SHA}); using the one at step {previous:,d}"
    report = tmp_path / "report"
    args = ["eval", str(run), "--suite", "drive", "--sim", "mujoco", "--episodes", "1", "--out", str(report)]
    assert cli.main(args) == 0
    assert note in capsys.readouterr().err and (report / "report.json").is_file()
    out = tmp_path / "policy.pt2"
    assert cli.main(["export", str(run), "--out", str(out)]) == 0
    assert note in capsys.readouterr().err
    meta = (tmp_path / "policy.pt2.json").read_text()
    assert f'"checkpoint_step": {previous}' in meta


def test_undecodable_metrics_tail_is_dropped_and_reported(run, capsys, monkeypatch, no_finish):
    monkeypatch.chdir(ROOT)
    metrics = run / "metrics.jsonl"
    kept = metrics.read_bytes()
    metrics.write_bytes(kept + b'\xff\xfe{"step": 9\x80')  # not UTF-8, no newline
    assert resume(run, 640) == 0
    err = capsys.readouterr().err
    assert "metrics.jsonl: dropped 1 unreadable line" in err and "Traceback" not in err
    assert metrics.read_bytes().startswith(kept)  # the lines the kept checkpoint covers, untouched
    assert [r["step"] for r in read_metrics(run)] == [128, 256, 384, 512, 640]
