"""The policy file itself: what load and save refuse, each in one line, and nothing left behind."""

from __future__ import annotations

import json
import zipfile

import pytest
import torch

from twowheel.train.controllers import ControllerError
from twowheel.train.controllers.export import export as write
from twowheel.train.runs import policy_file as export


def _one_line(err: pytest.ExceptionInfo) -> str:
    msg = str(err.value)
    assert msg and "\n" not in msg
    return msg


class Affine(torch.nn.Module):
    """A stand-in policy core: one dense layer."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.lin = torch.nn.Linear(n, 4)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.lin(obs)


def _save_raw(path, module: torch.nn.Module, n: int, extra: dict) -> None:
    """torch.export.save of `module` on [B, n] inputs, with `extra` files: not through our save."""
    with open(path, "wb") as f:
        dynamic = ({0: torch.export.Dim("batch")},)
        program = torch.export.export(module, (torch.zeros(2, n),), dynamic_shapes=dynamic)
        torch.export.save(program, f, extra_files=extra)


def test_load_rejects_what_is_not_a_policy(meta, tmp_path):
    with pytest.raises(export.ExportError, match="no such file") as err:
        export.load(tmp_path / "missing.pt2")
    _one_line(err)

    (tmp_path / "text.pt2").write_text("not a model\n")
    with pytest.raises(export.ExportError, match="not a torch.export file") as err:
        export.load(tmp_path / "text.pt2")
    _one_line(err)

    torch.save({"weights": torch.zeros(3)}, tmp_path / "pickle.pt2")  # torch.save, not torch.export
    with pytest.raises(export.ExportError, match="not a torch.export file") as err:
        export.load(tmp_path / "pickle.pt2")
    _one_line(err)

    _save_raw(tmp_path / "bare.pt2", Affine(21), 21, {})  # no metadata
    with pytest.raises(export.ExportError, match="without twowheel metadata") as err:
        export.load(tmp_path / "bare.pt2")
    _one_line(err)

    _save_raw(tmp_path / "other.pt2", Affine(21), 21, {"meta.json": json.dumps({"format": "something-else"})})
    with pytest.raises(export.ExportError, match="not a twowheel policy") as err:
        export.load(tmp_path / "other.pt2")
    _one_line(err)

    # a self-consistent policy on a different observation layout: 22 inputs
    wide = {**meta, "obs_fields": [*meta["obs_fields"], ["extra", 1]], "obs_size": 22}
    wide["obs_scale"] = [*meta["obs_scale"], 1.0]
    with pytest.raises(export.ExportError, match="observations") as err:  # our save checks its own file
        export.save(Affine(22), wide, tmp_path / "wide.pt2")
    assert ".tmp" not in _one_line(err) and "wide.pt2" in str(err.value)
    assert not list(tmp_path.glob("wide.pt2*")) and not list(tmp_path.glob(".wide*"))
    _save_raw(
        tmp_path / "wide.pt2", export.CommandPolicy(Affine(22), wide), 22, {"meta.json": json.dumps(wide)}
    )
    with pytest.raises(export.ExportError, match="policy takes 22 observations .* task gives 21") as err:
        export.load(tmp_path / "wide.pt2")
    _one_line(err)
    assert export.load(tmp_path / "wide.pt2", check_task=False)[1]["obs_size"] == 22


def test_a_torchscript_file_from_before_asks_to_be_re_exported(tmp_path):
    with zipfile.ZipFile(tmp_path / "old.pt", "w") as z:  # the layout of a torch.jit.save archive
        z.writestr("old/code/__torch__.py", "")
        z.writestr("old/extra/meta.json", "{}")
    with pytest.raises(export.ExportError, match="TorchScript .* re-export it") as err:
        export.load(tmp_path / "old.pt")
    _one_line(err)


def test_export_rejects_bad_input_and_writes_nothing(spec, meta, lqr_case, tmp_path):
    with pytest.raises(export.ExportError, match="ctrl_dt"):
        export.make_meta(spec, ctrl_dt=0.0, kind="lqr")
    with pytest.raises(export.ExportError, match="obs_size"):
        export.save(Affine(21), {**meta, "obs_size": 20}, tmp_path / "p.pt2")
    with pytest.raises(export.ExportError, match="unknown controller kind"):
        export.save(Affine(21), {**meta, "kind": "dqn"}, tmp_path / "p.pt2")
    with pytest.raises(export.ExportError, match="obs_history must be a positive int"):
        export.save(Affine(21), {**meta, "obs_history": 0}, tmp_path / "p.pt2")
    with pytest.raises(export.ExportError, match="state_size 0 does not hold 2 earlier observations"):
        export.save(Affine(21), {**meta, "obs_history": 3}, tmp_path / "p.pt2")
    assert list(tmp_path.iterdir()) == []
    from twowheel.train import controllers

    with pytest.raises(ControllerError, match="already an exported policy"):
        write(controllers.load(str(lqr_case[0])), tmp_path / "again.pt2")
    module, _ = export.load(lqr_case[0])
    with pytest.raises(Exception, match="21"):
        module(torch.zeros(2, 20))


def test_a_junk_file_is_one_line_and_torch_logs_nothing(tmp_path, capfd):
    (tmp_path / "junk.pt2").write_bytes(b"\x00junk" * 64)
    with pytest.raises(export.ExportError, match="not a torch.export file") as err:
        export.load(tmp_path / "junk.pt2")
    _one_line(err)
    assert capfd.readouterr().err == ""  # torch's loader, handed such a file, logs a traceback


def test_an_older_policy_pt_name_loads(lqr_case, tmp_path):
    old = tmp_path / "policy.pt"
    old.write_bytes(lqr_case[0].read_bytes())
    assert export.load(old)[1] == export.load(lqr_case[0])[1]


class Steps(Affine):
    """A stand-in core with state: counts its steps."""

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.lin(obs), state + 1.0


@pytest.mark.parametrize("core", [Affine, Steps])
def test_the_program_takes_float64_as_float32(meta, tmp_path, core):
    stateful = core is Steps
    path = tmp_path / "p.pt2"
    export.save(core(21), {**meta, "state_size": 1 if stateful else 0}, path)
    module, _ = export.load(path)
    obs = torch.randn(3, 21, generator=torch.Generator().manual_seed(0))
    inputs = (obs, torch.zeros(3, 1)) if stateful else (obs,)
    out32 = module(*inputs)
    out64 = module(*(x.double() for x in inputs))
    for a, b in zip(torch.utils._pytree.tree_leaves(out32), torch.utils._pytree.tree_leaves(out64)):
        assert b.dtype == torch.float32 and torch.equal(a, b)


def test_metadata_that_disagrees_with_the_programs_inputs_is_one_line(meta, tmp_path):
    export.save(Steps(21), {**meta, "state_size": 1}, tmp_path / "steps.pt2")
    program = torch.export.load(str(tmp_path / "steps.pt2"))
    with open(tmp_path / "nostate.pt2", "wb") as f:
        torch.export.save(program, f, extra_files={"meta.json": json.dumps({**meta, "state_size": 0})})
    with pytest.raises(
        export.ExportError, match=r"takes \(obs, state\), but its metadata says state_size 0"
    ) as e:
        export.load(tmp_path / "nostate.pt2")
    _one_line(e)
