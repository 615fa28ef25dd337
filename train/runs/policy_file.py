"""The exported policy file: a torch.export ExportedProgram plus its metadata, needing only torch.

    extra = {"meta.json": ""}
    policy = torch.export.load(path, extra_files=extra).module()
    meta = json.loads(extra["meta.json"])              # the same JSON as <path>.json
    commands = policy(obs)                              # meta["state_size"] == 0
    commands, state = policy(obs, state)                # meta["state_size"] > 0 (`lqr`, a history)

The program maps a float32 observation batch [B, OBS_SIZE] (the scaled observation of envs/task.py)
to actuator commands [B, 4]: wheel torques [N m] and leg slide targets [m], in actuator order
(`meta['commands']` names it). Inside it: the controller's torch form (Controller.to_torch), the
clip to [-1, 1] and envs.task.action_to_ctrl's scaling. A policy with state takes it and returns it,
[B, meta['state_size']]; zeros start every episode afresh. A policy trained on its last
`meta['obs_history']` observations (absent: 1) keeps them in that state and still takes one
observation a step: state = [1 once begun, the earlier frames oldest first] (mlp_torch.HistoryMLP).
"""

from __future__ import annotations

import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ...envs.task import ACTIONS, OBS_FIELDS, OBS_SIZE, TaskSpec
from ..config import registry
from . import atomic

FORMAT = "twowheel-policy"
FORMAT_VERSION = 2  # 1 was TorchScript
META_FILE = "meta.json"
KINDS = registry.POLICY_KINDS  # an algorithm's trained policy, or a classical law
_UNITS = {"wheel": "N m", "leg": "m"}


class ExportError(ValueError):
    """A controller that cannot be exported, or a file that is not a twowheel policy (one line)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


def make_meta(spec: TaskSpec, *, ctrl_dt: float, kind: str, **extra: Any) -> dict[str, Any]:
    """The metadata of a policy on `spec`: obs layout, scaling, rate, state size."""
    if not (isinstance(ctrl_dt, int | float) and np.isfinite(ctrl_dt) and ctrl_dt > 0):
        raise ExportError(f"ctrl_dt must be a positive number of seconds, got {ctrl_dt!r}")
    commands = [ACTIONS[i] for i in spec.ctrl_order]  # action_to_ctrl's output order
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "obs_fields": [[name, int(n)] for name, n in OBS_FIELDS],
        "obs_size": OBS_SIZE,
        "obs_scale": [float(v) for v in np.asarray(spec.obs_scale).ravel()],
        "actions": list(ACTIONS),
        "commands": commands,
        "command_units": [_UNITS[c.split("_")[0]] for c in commands],
        "torque_limit": float(spec.torque_limit),
        "leg_mid": float(spec.leg_mid),
        "leg_half": float(spec.leg_half),
        "leg_range": [float(spec.leg_lo), float(spec.leg_hi)],
        "ctrl_dt": float(ctrl_dt),
        "control_hz": 1.0 / float(ctrl_dt),
        "state_size": 0,
    }
    meta.update(extra)
    return meta


def check_meta(meta: Any, where: str = "meta") -> dict[str, Any]:
    """`meta` if it describes a twowheel policy consistently; ExportError naming the problem."""
    if not isinstance(meta, dict):
        raise ExportError(f"{where}: metadata is not a JSON object")
    if meta.get("format") != FORMAT:
        raise ExportError(
            f"{where}: not a twowheel policy (format {meta.get('format')!r}, expected {FORMAT!r})"
        )
    need = {
        "kind": str,
        "obs_fields": list,
        "obs_size": int,
        "obs_scale": list,
        "actions": list,
        "commands": list,
        "torque_limit": (int, float),
        "leg_mid": (int, float),
        "leg_half": (int, float),
        "ctrl_dt": (int, float),
        "state_size": int,
    }
    for key, typ in need.items():
        if not isinstance(meta.get(key), typ) or isinstance(meta.get(key), bool):
            raise ExportError(f"{where}: metadata key {key!r} missing or of the wrong type")
    if meta["kind"] not in KINDS:
        raise ExportError(f"{where}: unknown controller kind {meta['kind']!r} (known: {', '.join(KINDS)})")
    try:
        sizes = [int(n) for _, n in meta["obs_fields"]]
    except (TypeError, ValueError):
        raise ExportError(f"{where}: obs_fields must be [name, size] pairs") from None
    if sum(sizes) != meta["obs_size"] or len(meta["obs_scale"]) != meta["obs_size"]:
        raise ExportError(
            f"{where}: obs_size {meta['obs_size']} disagrees with obs_fields ({sum(sizes)}) "
            f"or obs_scale ({len(meta['obs_scale'])})"
        )
    acts, cmds = meta["actions"], meta["commands"]
    if len(acts) != 4 or sorted(acts) != sorted(cmds) or len(set(acts)) != 4:
        raise ExportError(f"{where}: actions {acts} and commands {cmds} must name the same 4 actuators")
    for key in ("torque_limit", "leg_half", "ctrl_dt"):
        if not meta[key] > 0:
            raise ExportError(f"{where}: {key} must be positive, got {meta[key]}")
    if meta["state_size"] < 0:
        raise ExportError(f"{where}: state_size must be >= 0, got {meta['state_size']}")
    frames = meta.get("obs_history", 1)
    if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
        raise ExportError(f"{where}: obs_history must be a positive int, got {frames!r}")
    # `lqr` in the loop (train/laws/in_loop.py): its filter's state first, each frame with the estimate
    loop = meta.get("in_loop") or {}
    filt, frame = int(loop.get("filter_state", 0)), meta["obs_size"] + int(loop.get("estimate_size", 0))
    if frames > 1 and meta["state_size"] != filt + 1 + (frames - 1) * frame:
        held = f"{filt} + 1 + {frames - 1} x {frame}" if filt else f"1 + {frames - 1} x {frame}"
        raise ExportError(
            f"{where}: state_size {meta['state_size']} does not hold {frames - 1} earlier observations "
            f"({held})"
        )
    return meta


class ActionToCommand(nn.Module):
    """envs.task.action_to_ctrl in torch: clip a to [-1, 1]; torque = a * limit, leg = mid + a * half."""

    def __init__(self, meta: dict[str, Any]) -> None:
        super().__init__()
        acts = list(meta["actions"])
        perm = [acts.index(c) for c in meta["commands"]]
        # action_to_ctrl: the first two actions are wheel torques, the last two leg targets
        scale = [meta["torque_limit"]] * 2 + [meta["leg_half"]] * 2
        offset = [0.0, 0.0] + [meta["leg_mid"]] * 2
        self.permute = perm != list(range(len(acts)))
        self.register_buffer("perm", torch.tensor(perm, dtype=torch.long))
        self.register_buffer("scale", torch.tensor([scale[i] for i in perm], dtype=torch.float32))
        self.register_buffer("offset", torch.tensor([offset[i] for i in perm], dtype=torch.float32))

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        a = torch.clamp(action, -1.0, 1.0)
        if self.permute:
            a = a.index_select(-1, self.perm)
        return torch.addcmul(self.offset, a, self.scale)


def as_float32(x: torch.Tensor) -> torch.Tensor:
    """`x` as float32, whatever float it came as.

    `aten._to_copy` rather than `Tensor.to`: torch.export pins a traced `.to`'s input dtype with an
    assertion, so a float64 observation would fail; this op converts it inside the program.
    """
    return torch.ops.aten._to_copy.default(x, dtype=torch.float32)


class CommandPolicy(nn.Module):
    """obs [B, obs_size] (float32 or float64) -> actuator commands [B, 4] float32: a controller's
    actions, clipped and scaled."""

    def __init__(self, core: nn.Module, meta: dict[str, Any]) -> None:
        super().__init__()
        self.core, self.to_command = core, ActionToCommand(meta)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.to_command(self.core(as_float32(obs)))


class StatefulCommandPolicy(CommandPolicy):
    """(obs [B, obs_size], state [B, state_size]) -> (commands [B, 4], next state), float32 out."""

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        action, state = self.core(as_float32(obs), as_float32(state))
        return self.to_command(action), state


def _first_line(e: BaseException) -> str:
    """The first sentence of an exception's message, whole words up to about 160 characters."""
    lines = str(e).strip().splitlines()
    sentence = lines[0].split(". ")[0].rstrip(".") if lines else type(e).__name__
    return sentence if len(sentence) <= 160 else sentence[:157].rsplit(" ", 1)[0] + " ..."


def example_inputs(meta: dict[str, Any], batch: int) -> tuple[torch.Tensor, ...]:
    """Zero inputs of the program: the observation, and the state of a policy with one."""
    obs = torch.zeros(batch, meta["obs_size"])
    return (obs, torch.zeros(batch, meta["state_size"])) if meta["state_size"] else (obs,)


def save(core: nn.Module, meta: dict[str, Any], path: str | os.PathLike) -> dict[str, Any]:
    """Export `core` (the controller's torch form) + scaling, check it loads back, write `path` and
    `<path>.json` atomically; returns the metadata."""
    meta = check_meta(dict(meta), "meta")
    try:
        text = json.dumps(meta, indent=2, sort_keys=True)
    except (TypeError, ValueError) as e:
        raise ExportError(f"meta: not JSON-serializable ({e})") from None
    wrapper = StatefulCommandPolicy if meta["state_size"] else CommandPolicy
    module = wrapper(core.float().eval().requires_grad_(False), meta).eval()
    for mod in module.modules():  # torch.export.save writes whole storages: a transposed view has none
        for name, buf in mod.named_buffers(recurse=False):
            setattr(mod, name, buf.contiguous())
    inputs = example_inputs(meta, 2)
    batch = torch.export.Dim("batch")
    try:
        program = torch.export.export(module, inputs, dynamic_shapes=tuple({0: batch} for _ in inputs))
    except Exception as e:  # a source module torch cannot capture
        raise ExportError(f"{meta['kind']}: cannot export the policy: {_first_line(e)}") from e
    path = Path(path)
    with atomic.replacing(path) as tmp:
        with open(tmp, "wb") as f:  # a file object: the temp name does not end in .pt2
            torch.export.save(program, f, extra_files={META_FILE: text})
        try:
            _, back = load(tmp)  # the file we hand out must pass our own check
        except ExportError as e:
            raise ExportError(str(e).replace(str(tmp), str(path))) from None
        if back != meta:
            raise ExportError(f"{path}: metadata did not survive the round trip")
    atomic.write(str(path) + ".json", text + "\n")  # the human-readable copy of the metadata
    return meta


def _archive_kind(path: Path) -> str | None:
    """ "pt2" (a torch.export archive), "torchscript" (the format before it) or None (neither).

    Read with zipfile first so that torch is never handed a file it cannot read: its loader logs
    a whole traceback as a warning before it raises.
    """
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            if any(n.endswith("/archive_format") and z.read(n).strip() == b"pt2" for n in names):
                return "pt2"
            return "torchscript" if any("/code/" in n for n in names) else None
    except (zipfile.BadZipFile, OSError):
        return None


def load(path: str | os.PathLike, *, check_task: bool = True) -> tuple[nn.Module, dict[str, Any]]:
    """(module, meta) of an exported twowheel policy; ExportError (one line) for anything else.

    With `check_task`, the observation layout must be envs.task's.
    """
    p = Path(path)
    if not p.is_file():
        raise ExportError(f"{p}: no such file")
    kind = _archive_kind(p)
    if kind == "torchscript":
        raise ExportError(
            f"{p}: a TorchScript policy from an older twowheel; re-export it "
            "(`twowheel export RUN_DIR --force`) to get a torch.export file"
        )
    if kind is None:
        raise ExportError(f"{p}: not a torch.export file (no pt2 archive in it)")
    extra = {META_FILE: ""}
    try:
        # A file object: an older export named .pt loads too, without torch warning. Some torch
        # builds (the GPU hosts') read the weights with torch.frombuffer over read-only bytes and
        # warn about it at every load; nothing writes to them, so the warning says nothing.
        with open(p, "rb") as f, warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="The given buffer is not writable")
            module = torch.export.load(f, extra_files=extra).module()
    except Exception as e:
        raise ExportError(f"{p}: not a torch.export file ({_first_line(e)})") from None
    text = extra[META_FILE]
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    if not text:
        raise ExportError(
            f"{p}: torch.export file without twowheel metadata ({META_FILE}); not a twowheel policy"
        )
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as e:
        raise ExportError(f"{p}: damaged metadata {META_FILE} ({e})") from None
    check_meta(meta, str(p))
    fields = [[name, n] for name, n in OBS_FIELDS]
    if check_task and (meta["obs_size"] != OBS_SIZE or meta["obs_fields"] != fields):
        raise ExportError(
            f"{p}: policy takes {meta['obs_size']} observations "
            f"({', '.join(f'{a}:{b}' for a, b in meta['obs_fields'])}), the task gives {OBS_SIZE} "
            f"({', '.join(f'{a}:{b}' for a, b in fields)})"
        )
    try:
        with torch.no_grad():
            out = module(*example_inputs(meta, 1))
    except Exception as e:
        if "flatten user inputs" in str(e):  # torch's message for a call with the wrong arguments
            takes = "(obs, state)" if not meta["state_size"] else "obs alone"
            raise ExportError(
                f"{p}: the program takes {takes}, but its metadata says state_size {meta['state_size']}"
            ) from None
        raise ExportError(
            f"{p}: policy fails on a [1, {meta['obs_size']}] observation ({_first_line(e)})"
        ) from None
    commands = out[0] if meta["state_size"] else out
    if tuple(commands.shape) != (1, len(meta["commands"])):
        raise ExportError(
            f"{p}: policy returns shape {tuple(commands.shape)}, expected (1, {len(meta['commands'])})"
        )
    return module, meta


def commands_to_actions(meta: dict[str, Any], commands: Any) -> np.ndarray:
    """Actuator commands [..., 4] (order meta['commands']) -> [-1, 1] actions (order meta['actions']).

    The inverse of the scaling inside the file: feed the result to our envs' `step`.
    """
    c = np.asarray(commands, dtype=np.float64)
    if c.shape[-1:] != (len(meta["commands"]),):
        raise ExportError(f"commands must be [..., {len(meta['commands'])}], got {c.shape}")
    acts, cmds = list(meta["actions"]), list(meta["commands"])
    x = c[..., [cmds.index(a) for a in acts]]  # back to action order
    out = np.empty_like(x)
    out[..., :2] = x[..., :2] / meta["torque_limit"]
    out[..., 2:] = (x[..., 2:] - meta["leg_mid"]) / meta["leg_half"]
    return out.astype(np.float32)
