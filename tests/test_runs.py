"""train/runs/run_dir.py: atomic checkpoints, keep-N, no overwrites, resume, metrics, curve."""

import dataclasses
import json
from datetime import datetime

import pytest

from twowheel.train.config import load_config
from twowheel.train.runs.metrics import MetricsLog, plot_curves, read_metrics
from twowheel.train.runs.run_dir import (
    RunDir,
    RunDirError,
    default_run_dir,
    is_run_dir,
    latest_run_dir,
    load_checkpoint,
)

META = {"obs_size": 4, "obs_layout": [["gravity", 3], ["gyro", 1]], "action_size": 2, "model_sha256": "abc"}


@pytest.fixture
def cfg(tmp_path):
    path = tmp_path / "balance.yaml"
    path.write_text(
        "task: balance\nalgo: brax_ppo\ntrain: {num_envs: 256, batch_size: 256, num_minibatches: 8}\n"
    )
    return load_config(path)


@pytest.fixture
def run(tmp_path, cfg):
    return RunDir.create(tmp_path / "run", cfg, resume=False)


def one_line(excinfo):
    message = str(excinfo.value)
    assert "\n" not in message
    return message


def test_new_run_writes_resolved_config(run, cfg):
    assert is_run_dir(run.path) and load_config(run.config_path) == cfg
    assert run.latest_checkpoint() is None and not run.resumed


def test_default_run_dir_name(tmp_path):
    now = datetime(2026, 12, 12, 11, 5, 9)
    path = default_run_dir("configs/balance_quick.yaml", root=tmp_path, now=now)
    assert path == tmp_path / "balance_quick-20261212-110509"
    path.mkdir()
    second = default_run_dir("configs/balance_quick.yaml", root=tmp_path, now=now)
    assert second.name.endswith("-110509-2")


def test_latest_run_dir(tmp_path, cfg):
    assert latest_run_dir("configs/balance.yaml", root=tmp_path) is None
    for name in ("balance-20261212-110509", "balance-20261212-110509-2", "balance-20261211-235959"):
        RunDir.create(tmp_path / name, cfg)
    (tmp_path / "balance-20261213-000000").mkdir()  # not a run
    RunDir.create(tmp_path / "balance_sb3-20261214-000000", cfg)  # another config's run
    assert latest_run_dir("configs/balance.yaml", root=tmp_path) == tmp_path / "balance-20261212-110509-2"


def test_checkpoint_round_trip(run):
    ckpt = run.save_checkpoint(1000, b"weights", META)
    assert ckpt.path == run.ckpt_dir / "000000001000" and ckpt.step == 1000
    meta, payload = run.load_checkpoint(expected={k: META[k] for k in ("obs_layout", "model_sha256")})
    assert payload == b"weights"
    assert meta["step"] == 1000 and meta["payload_size"] == 7 and meta["obs_size"] == 4
    assert isinstance(meta["saved_at"], float) and len(meta["payload_sha256"]) == 64
    assert load_checkpoint(ckpt.path) == (meta, payload)
    assert not list(run.ckpt_dir.glob(".tmp-*"))


def test_partial_and_truncated_checkpoints_are_skipped(run):
    run.save_checkpoint(100, b"a" * 100, META)
    good = run.save_checkpoint(200, b"b" * 100, META)
    # a crash mid-write: a temp dir holding a payload and no meta
    tmp = run.ckpt_dir / ".tmp-crash"
    tmp.mkdir()
    (tmp / "payload.bin").write_bytes(b"c" * 50)
    # a newer step dir whose payload was cut short
    bad = run.save_checkpoint(300, b"d" * 100, META)
    (bad.path / "payload.bin").write_bytes(b"d" * 60)
    # and one whose meta.json is torn
    torn = run.save_checkpoint(400, b"e" * 100, META)
    (torn.path / "meta.json").write_text('{"step": 400, "payl')
    assert run.latest_checkpoint().path == good.path
    assert [c.step for c in run.checkpoints()] == [100, 200]
    assert run.load_checkpoint()[1] == b"b" * 100
    with pytest.raises(RunDirError) as e:
        load_checkpoint(bad.path)
    assert "damaged" in one_line(e) and "truncated" in str(e.value) and str(bad.path) in str(e.value)
    with pytest.raises(RunDirError) as e:
        load_checkpoint(torn.path)
    assert "meta.json" in one_line(e)


def test_corrupted_payload_and_mismatched_env_refused(run):
    ckpt = run.save_checkpoint(100, b"x" * 10, META)
    (ckpt.path / "payload.bin").write_bytes(b"y" * 10)  # same size, other bytes
    with pytest.raises(RunDirError) as e:
        run.load_checkpoint(ckpt)
    assert "sha256" in one_line(e)
    ckpt = run.save_checkpoint(200, b"x" * 10, META)
    with pytest.raises(RunDirError) as e:
        run.load_checkpoint(ckpt, expected={"obs_layout": [["gravity", 3], ["gyro", 3]]})
    assert "obs_layout" in one_line(e) and str(ckpt.path) in str(e.value)
    with pytest.raises(RunDirError) as e:
        run.load_checkpoint(ckpt, expected={"model_sha256": "def"})
    assert "model_sha256" in one_line(e)
    assert run.load_checkpoint(ckpt, expected={"obs_layout": (("gravity", 3), ("gyro", 1))})  # tuples ok


def test_no_checkpoint_to_load(run):
    with pytest.raises(RunDirError) as e:
        run.load_checkpoint()
    assert "no complete checkpoint" in one_line(e)


def test_keeps_newest_n(run):
    for step in range(100, 700, 100):
        run.save_checkpoint(step, str(step).encode(), META)
    assert [c.step for c in run.checkpoints()] == [400, 500, 600]
    assert sorted(p.name for p in run.ckpt_dir.iterdir()) == ["000000000400", "000000000500", "000000000600"]


def test_same_step_twice_replaces(run):
    run.save_checkpoint(100, b"old", META)
    run.save_checkpoint(100, b"new", META)
    assert run.load_checkpoint()[1] == b"new" and len(run.checkpoints()) == 1
    assert sorted(p.name for p in run.ckpt_dir.iterdir()) == ["000000000100"]


def test_refuses_to_overwrite_a_run(run, cfg):
    before = run.config_path.read_bytes()
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, cfg, resume=False)
    assert one_line(e) == (
        f"{run.path} already holds a run; pass --resume to continue it or --run-dir to start a new one"
    )
    assert run.config_path.read_bytes() == before


def test_refuses_a_non_empty_non_run_dir(tmp_path, cfg):
    other = tmp_path / "photos"
    other.mkdir()
    (other / "cat.jpg").write_bytes(b"meow")
    with pytest.raises(RunDirError) as e:
        RunDir.create(other, cfg)
    assert str(other) in one_line(e) and "not empty" in str(e.value)
    assert sorted(p.name for p in other.iterdir()) == ["cat.jpg"]
    with pytest.raises(RunDirError):
        RunDir.create(other / "cat.jpg", cfg)  # a file
    empty = tmp_path / "empty"
    empty.mkdir()
    assert is_run_dir(RunDir.create(empty, cfg).path)


def test_resume_needs_a_run(tmp_path, cfg):
    with pytest.raises(RunDirError) as e:
        RunDir.create(tmp_path / "nothing", cfg, resume=True)
    assert "holds no run to resume" in one_line(e)
    assert not (tmp_path / "nothing").exists()


def test_resume_config_must_match_except_length(run, cfg):
    changed = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, learning_rate=1e-3))
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, changed, resume=True)
    assert "train.learning_rate" in one_line(e) and "0.0003" in str(e.value) and "0.001" in str(e.value)
    env_changed = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, friction=(0.1, 0.2)))
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, env_changed, resume=True)
    assert "env.friction" in one_line(e)
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, dataclasses.replace(cfg, seed=1), resume=True)
    assert "seed" in one_line(e)
    assert load_config(run.config_path) == cfg  # nothing rewritten

    run.save_checkpoint(100, b"a", META)
    longer = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, num_timesteps=2 * cfg.timesteps))
    resumed = RunDir.create(run.path, longer, resume=True)
    assert resumed.resumed and resumed.config == longer
    assert load_config(run.config_path) == longer  # the run now says how long it trains


def test_resume_finds_latest_checkpoint_and_cleans_temps(run, cfg):
    run.save_checkpoint(100, b"a", META)
    run.save_checkpoint(200, b"b", META)
    (run.ckpt_dir / ".tmp-crash").mkdir()
    resumed = RunDir.create(run.path, cfg, resume=True)
    assert resumed.resume_from.step == 200
    assert not (run.ckpt_dir / ".tmp-crash").exists()


def test_metrics_lines_and_resume_truncation(run, cfg):
    with run.metrics() as log:
        for step in (100, 200, 300, 400):
            log.log(step, {"reward": step / 100, "reward/alive": 1.0})
    lines = run.metrics_path.read_text().splitlines()
    assert len(lines) == 4 and json.loads(lines[0])["step"] == 100
    assert all({"step", "wall_time", "reward", "reward/alive"} <= set(json.loads(x)) for x in lines)
    run.save_checkpoint(200, b"ckpt", META)
    with open(run.metrics_path, "a") as f:
        f.write('{"step": 500, "rew')  # a line torn by a crash
    resumed = RunDir.create(run.path, cfg, resume=True)
    with resumed.metrics() as log:
        assert [r["step"] for r in read_metrics(run.path)] == [100, 200]
        log.log(300, {"reward": 9.0})
    records = read_metrics(run.path)
    assert [r["step"] for r in records] == [100, 200, 300] and records[-1]["reward"] == 9.0
    assert records[-1]["wall_time"] >= records[1]["wall_time"]  # the clock goes on across a resume


def test_resume_without_a_usable_checkpoint_is_refused_and_changes_nothing(run, cfg):
    with run.metrics() as log:
        log.log(100, reward=1.0)
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, cfg, resume=True)
    assert "no usable checkpoint" in one_line(e) and "none was written" in str(e.value)
    ckpt = run.save_checkpoint(100, b"x" * 10, META)
    (ckpt.path / "payload.bin").write_bytes(b"y" * 10)  # same size, other bytes
    before = run.metrics_path.read_bytes()
    with pytest.raises(RunDirError) as e:
        RunDir.create(run.path, cfg, resume=True)
    assert "every checkpoint is damaged" in one_line(e) and "sha256" in str(e.value)
    assert run.metrics_path.read_bytes() == before


def test_scan_says_why_each_step_dir_was_skipped(run):
    run.save_checkpoint(100, b"a" * 10, META)
    flipped = run.save_checkpoint(200, b"b" * 10, META)
    cut = run.save_checkpoint(300, b"c" * 10, META)
    (flipped.path / "payload.bin").write_bytes(b"b" * 9 + b"c")
    (cut.path / "payload.bin").write_bytes(b"c" * 5)
    (run.ckpt_dir / "000000000400").mkdir()  # no meta.json
    complete, skipped = run.scan()
    assert [c.step for c in complete] == [100]
    assert [(s.step, s.why) for s in skipped] == [
        (200, "payload.bin does not match the sha256 in meta.json"),
        (300, "payload.bin is truncated"),
        (400, "meta.json is missing or unreadable"),
    ]


def test_metrics_resume_cuts_in_place_and_keeps_the_covered_bytes(run):
    with run.metrics() as log:
        for step in (100, 200, 300):
            log.log(step, reward=1.0)
    covered = run.metrics_path.read_bytes()[: run.metrics_path.read_bytes().index(b'{"step": 300')]
    with open(run.metrics_path, "ab") as f:
        f.write(b'{"step": 400, "rew\xff\xfe')  # a torn, undecodable tail
    inode, size = run.metrics_path.stat().st_ino, run.metrics_path.stat().st_size
    log = MetricsLog(run.metrics_path, resume_step=200)
    log.log(300, reward=2.0)
    log.close()
    cut = size - len(covered)
    assert log.dropped == (
        f"dropped 1 line past step 200 and 1 unreadable line (torn or not UTF-8 JSON): {cut} bytes at the end"
    )
    data = run.metrics_path.read_bytes()
    assert data.startswith(covered) and run.metrics_path.stat().st_ino == inode  # not rewritten
    assert [r["step"] for r in read_metrics(run.path)] == [100, 200, 300]
    assert read_metrics(run.path)[-1]["reward"] == 2.0


def test_metrics_accept_numpy_scalars(run):
    np = pytest.importorskip("numpy")
    with run.metrics() as log:
        record = log.log(np.int64(100), {"reward": np.float32(1.5), "reward/pitch": np.float64(-0.25)})
    assert record["step"] == 100 and read_metrics(run.path)[0]["reward"] == 1.5


def test_curve_png_written(run):
    assert plot_curves(run.path) is None  # nothing logged yet
    with run.metrics() as log:
        for i, step in enumerate(range(0, 5000, 1000)):
            log.log(step, {"reward": float(i), "reward/alive": 1.0, "reward/pitch": -0.1 * i, "loss": 0.5})
    png = plot_curves(run.path)
    assert png == run.curve_path and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(run.path.glob(".*tmp*"))


def test_open_existing_run(run, cfg, tmp_path):
    assert RunDir.open(run.path).config == cfg
    with pytest.raises(RunDirError) as e:
        RunDir.open(tmp_path)
    assert "not a run directory" in one_line(e)
    run.config_path.write_text("task: balance\nalgo: brax_ppo\ntrain: {num_envs: -1}\n")
    with pytest.raises(RunDirError) as e:
        RunDir.open(run.path)
    assert str(run.config_path) in one_line(e) and "train.num_envs" in str(e.value)
