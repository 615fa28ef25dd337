"""Every command meets bad input with exit 2, one line naming what is wrong, and nothing written."""

import json
import shutil
from pathlib import Path

import pytest
import torch

from twowheel.train import cli

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "configs/balance_quick.yaml")
SHIPPED = ROOT / "checkpoints/shipped-balance-cpu"


def _file(tmp: Path, name: str, data: bytes | str) -> str:
    path = tmp / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return str(path)


def _run_copy(tmp: Path, edit) -> str:
    """A copy of the shipped CPU balance run with its checkpoint edited by `edit(ckpt_dir)`."""
    run = tmp / "run"
    shutil.copytree(
        SHIPPED, run, ignore=shutil.ignore_patterns("eval*", "tensorboard", "*.png", "policy.pt2*")
    )
    edit(next((run / "ckpt").iterdir()))
    return str(run)


def _truncate(ckpt: Path) -> None:
    payload = ckpt / "payload.bin"
    payload.write_bytes(payload.read_bytes()[:1000])


def _other_layout(ckpt: Path) -> None:
    meta = json.loads((ckpt / "meta.json").read_text())
    meta["obs_size"], meta["obs_layout"] = 19, meta["obs_layout"][:-1] + [["last_action", 2]]
    (ckpt / "meta.json").write_text(json.dumps(meta))


def _other_robot(ckpt: Path) -> None:
    meta = json.loads((ckpt / "meta.json").read_text())
    meta["model_sha256"] = "0" * 64
    (ckpt / "meta.json").write_text(json.dumps(meta))


TRAIN_CASES = {  # name: (config file maker, overrides, words the message must hold)
    "unknown key": (None, ["train.num_env=3"], ["train.num_env", "did you mean train.num_envs"]),
    "misspelled env key": (None, ["env.push_intervl_s=1"], ["env.push_intervl_s", "push_interval_s"]),
    "wrong type": (None, ["env.ctrl_dt=fast"], ["env.ctrl_dt", "number"]),
    "zero size": (None, ["train.num_envs=0"], ["train.num_envs", "positive"]),
    "negative size": (None, ["train.num_timesteps=-5"], ["train.num_timesteps", "positive"]),
    "batches do not divide": (None, ["train.batch_size=100"], ["multiple of num_envs"]),
    "control period under physics step": (None, ["env.ctrl_dt=0.001"], ["env.ctrl_dt", "physics step"]),
    "control period not whole physics steps": (
        None,
        ["env.ctrl_dt=0.0213"],
        ["env.ctrl_dt", "not a whole number of physics steps"],
    ),
    "leg range outside the joint": (None, ["env.leg_range=[0.02,0.5]"], ["env.leg_range", "(leg joint)"]),
    "leg range upside down": (None, ["env.leg_range=[0.1,0.05]"], ["env.leg_range", "lo < hi"]),
    "torque limit of the wrong sign": (
        None,
        ["env.motor_strength=[-1.0,-0.5]"],
        ["env.motor_strength", "0 <"],
    ),
    "tracking width of zero": (None, ["env.tracking_width=[0.0,0.25]"], ["env.tracking_width", "> 0"]),
    "position width of zero": (None, ["env.position_width=0"], ["env.position_width", "> 0"]),
    "not-a-number learning rate": (None, ["train.learning_rate=.nan"], ["train.learning_rate", "finite"]),
    "infinite training length": (None, ["train.num_timesteps=.inf"], ["train.num_timesteps", "int"]),
    "infinite reward scale": (None, ["env.reward_scales.alive=.inf"], ["env.reward_scales.alive", "finite"]),
    "not-a-number reward scale": (
        None,
        ["env.reward_scales.pitch=.nan"],
        ["env.reward_scales.pitch", "finite"],
    ),
    "infinite episode": (None, ["env.episode_s=.inf"], ["env.episode_s", "finite"]),
    "infinite push": (None, ["env.push_speed=.inf"], ["env.push_speed", "finite"]),
    "infinite control period": (None, ["env.ctrl_dt=.inf"], ["env.ctrl_dt", "finite"]),
    "infinite list entry": (None, ["env.friction=[0.5,.inf]"], ["env.friction[1]", "finite"]),
    "control period of seconds": (None, ["env.ctrl_dt=0.5"], ["env.ctrl_dt", "longer than 0.1 s"]),
    "episode of days": (None, ["env.episode_s=100000"], ["env.episode_s", "at most"]),
    "push at highway speed": (None, ["env.push_speed=30"], ["env.push_speed", "at most 5 m/s"]),
    "deeply nested yaml": (
        lambda t: _file(t, "deep.yaml", "task: balance\nalgo: brax_ppo\nenv: " + "[" * 500 + "]" * 500),
        [],
        ["deep.yaml", "nested more than"],
    ),
    "huge yaml": (
        lambda t: _file(t, "huge.yaml", "task: balance\nalgo: brax_ppo\n" + "#" * (2 << 20)),
        [],
        ["huge.yaml", "bytes; a config is at most"],
    ),
    "yaml alias bomb": (
        lambda t: _file(t, "bomb.yaml", "a: &a [1, 1, 1, 1]\nb: &b [*a, *a, *a, *a]\nc: [*b, *b, *b, *b]\n"),
        [],
        ["bomb.yaml", "aliases"],
    ),
    "missing file": (lambda t: str(t / "nope.yaml"), [], ["nope.yaml"]),
    "unreadable file": (lambda t: _file(t, "bin.yaml", b"\xff\xfe\x00task"), [], ["bin.yaml"]),
    "yaml not a mapping": (
        lambda t: _file(t, "list.yaml", "- task: balance\n"),
        [],
        ["list.yaml", "mapping"],
    ),
}


@pytest.mark.parametrize("name", list(TRAIN_CASES))
def test_train_rejects(name, tmp_path, capsys):
    make, overrides, words = TRAIN_CASES[name]
    config = make(tmp_path) if make else QUICK
    run = tmp_path / "r"
    assert cli.main(["train", config, *overrides, "--run-dir", str(run)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), lines
    assert not run.exists()


EVAL_CASES = {  # name: (controller maker, words)
    "not a run directory": (lambda t: str(t), ["not a run directory"]),
    "truncated checkpoint": (lambda t: _run_copy(t, _truncate), ["no complete checkpoint"]),
    "other observation layout": (lambda t: _run_copy(t, _other_layout), ["obs_layout", "observation layout"]),
    "other robot": (lambda t: _run_copy(t, _other_robot), ["model_sha256"]),
    "exported file that is not a policy": (lambda t: _file(t, "notes.pt2", "hello"), ["notes.pt2"]),
    "torch file that is not a policy": (
        lambda t: (torch.save(torch.zeros(3), t / "tensor.pt2"), str(t / "tensor.pt2"))[1],
        ["tensor.pt2"],
    ),
}


@pytest.mark.parametrize("name", list(EVAL_CASES))
def test_eval_and_export_reject(name, tmp_path, capsys):
    make, words = EVAL_CASES[name]
    source = tmp_path / "src"
    source.mkdir()
    controller = make(source)
    out = tmp_path / "report"
    assert cli.main(["eval", controller, "--episodes", "1", "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), lines
    assert not out.exists()
    if Path(controller).is_dir() and (Path(controller) / "config.yaml").exists():
        assert cli.main(["export", controller]) == 2  # nothing to export either
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert not (Path(controller) / "policy.pt2").exists()


def test_resume_with_another_config_is_refused(tmp_path, capsys):
    run = _run_copy(tmp_path, lambda ckpt: None)
    before = sorted(p.name for p in Path(run).rglob("*"))
    own = str(Path(run) / "config.yaml")  # the run's config but for the learning rate
    assert cli.main(["train", own, "train.learning_rate=0.1", "--run-dir", run, "--resume"]) == 2
    line = capsys.readouterr().err.strip()
    assert "--resume" in line and "learning_rate" in line and len(line.splitlines()) == 1
    assert sorted(p.name for p in Path(run).rglob("*")) == before


def test_unwritable_outputs_exit_2_before_any_work(tmp_path, capsys, monkeypatch):
    """A path under a regular file: no one, root included, can create it."""
    from twowheel.train import controllers, launch
    from twowheel.train.eval import evaluate

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the output path was checked")

    for module, name in ((evaluate, "evaluate"), (controllers, "load"), (launch, "train")):
        monkeypatch.setattr(module, name, no_work)
    blocker = Path(_file(tmp_path, "file", "not a directory"))
    commands = {
        "eval": ["eval", "lqr", "--episodes", "1", "--out", str(blocker / "report")],
        "export": ["export", "lqr", "--out", str(blocker / "lqr.pt2")],
        "train": ["train", QUICK, "--run-dir", str(blocker / "run")],
    }
    for name, args in commands.items():
        assert cli.main(args) == 2, name
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and str(blocker) in lines[0] and "Traceback" not in lines[0], lines
        assert "is a file, not a" in lines[0] or "Not a directory" in lines[0], lines
    assert blocker.read_text() == "not a directory"


def test_outputs_that_exist_are_refused_without_force(tmp_path, capsys):
    notes = Path(_file(tmp_path, "notes.pt2", "a user's own file"))
    assert cli.main(["export", str(SHIPPED), "--out", str(notes)]) == 2
    line = capsys.readouterr().err.strip()
    assert str(notes) in line and "--force" in line and len(line.splitlines()) == 1
    assert notes.read_text() == "a user's own file" and not Path(f"{notes}.json").exists()
    report = tmp_path / "report"
    report.mkdir()
    (report / "report.md").write_text("an older report")
    assert cli.main(["eval", "lqr", "--episodes", "1", "--out", str(report)]) == 2
    assert "--force" in capsys.readouterr().err
    assert cli.main(["export", str(SHIPPED), "--out", str(notes), "--force"]) == 0
    assert notes.read_bytes()[:2] == b"PK" and Path(f"{notes}.json").is_file()  # a torch archive now


def test_an_unexpected_error_is_one_line_exit_1_and_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    from twowheel.train.eval import evaluate

    def broken(*args, **kwargs):
        raise RuntimeError("simulator fell over\nwith a second line")

    monkeypatch.setattr(evaluate, "evaluate", broken)
    args = ["eval", "lqr", "--episodes", "1", "--out", str(tmp_path / "report")]
    assert cli.main(args) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        "twowheel eval: unexpected error: RuntimeError: simulator fell over "
        "(rerun with --debug or TWOWHEEL_DEBUG=1 for the traceback)"
    ]
    assert cli.main([*args[:-1], str(tmp_path / "again"), "--debug"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "RuntimeError: simulator fell over" in err
