"""Export any controller (Brax PPO, SB3 PPO, the LQR) as ONE TorchScript file that needs only torch.

The file maps a float32 observation batch [..., OBS_SIZE] (the scaled observation of envs/task.py)
to actuator commands [..., 4]: wheel torques [N m] and leg slide targets [m], in actuator order,
which is the order of envs.task.ACTIONS (`meta['commands']` names it). Inside it: observation
normalization, the network (or the LQR's state estimate and gain schedule), the deterministic
action with its squashing, the clip to [-1, 1] and envs.task.action_to_ctrl's scaling.

What a user needs to run it travels with it, three times over:
- `meta.json` inside the file (`torch.jit.load(path, _extra_files={'meta.json': ''})`),
- ScriptModule attributes (`m.kind`, `m.ctrl_dt`, `m.obs_names`, `m.obs_sizes`, `m.obs_scale`,
  `m.action_names`, `m.command_names`, `m.torque_limit`, `m.leg_mid`, `m.leg_half`,
  `m.metadata()` (the same JSON)), and
- `<path>.json` beside the file.
`m.actions(obs)` gives the [-1, 1] actions (order ACTIONS) before scaling.

Only numpy, torch and json are imported at module level: jax/brax, stable-baselines3 and the envs
are imported where a function needs them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from twowheel.train import atomic

FORMAT = "twowheel-policy"
FORMAT_VERSION = 1
META_FILE = "meta.json"
KINDS = ("brax_ppo", "sb3_ppo", "lqr")
_ALIASES = {"brax": "brax_ppo", "brax_ppo": "brax_ppo", "sb3": "sb3_ppo", "sb3_ppo": "sb3_ppo", "lqr": "lqr"}
_ACTIVATIONS = {"swish": nn.SiLU, "silu": nn.SiLU, "relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
_UNITS = {"wheel": "N m", "leg": "m"}


class ExportError(ValueError):
    """A controller that cannot be exported, or a file that is not a twowheel policy (one line)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


# --------------------------------------------------------------------------------------- meta


def make_meta(spec: Any, *, ctrl_dt: float, kind: str | None = None, **extra: Any) -> dict[str, Any]:
    """The metadata of a policy on `spec` (an envs.task.TaskSpec): obs layout, scaling, rate."""
    from twowheel.envs.task import ACTIONS, OBS_FIELDS

    if not (isinstance(ctrl_dt, int | float) and np.isfinite(ctrl_dt) and ctrl_dt > 0):
        raise ExportError(f"ctrl_dt must be a positive number of seconds, got {ctrl_dt!r}")
    commands = [ACTIONS[i] for i in spec.ctrl_order]  # action_to_ctrl's output order
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "obs_fields": [[name, int(n)] for name, n in OBS_FIELDS],
        "obs_size": int(sum(n for _, n in OBS_FIELDS)),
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
    }
    meta.update(extra)
    return meta


def _check_meta(meta: Any, where: str = "meta") -> dict[str, Any]:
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
    return meta


def _meta_json(meta: dict[str, Any]) -> str:
    return json.dumps(meta, indent=2, sort_keys=True)


# ------------------------------------------------------------------------------- torch modules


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
        self.register_buffer("lo", torch.tensor([-1.0]))
        self.register_buffer("hi", torch.tensor([1.0]))

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        a = torch.clamp(action, self.lo, self.hi)
        if self.permute:
            a = a.index_select(-1, self.perm)
        return torch.addcmul(self.offset, a, self.scale)


class BraxMLP(nn.Module):
    """brax PPO's deterministic policy: normalize, MLP (activation between layers), tanh(loc)."""

    def __init__(self, obs_mean: np.ndarray, obs_std: np.ndarray, body: nn.Sequential) -> None:
        super().__init__()
        self.register_buffer("obs_mean", torch.as_tensor(np.asarray(obs_mean, np.float32)))
        self.register_buffer("obs_std", torch.as_tensor(np.asarray(obs_std, np.float32)))
        self.body = body

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.body((obs - self.obs_mean) / self.obs_std))


class SB3Actor(nn.Module):
    """SB3 ActorCriticPolicy's deterministic action: [VecNormalize], policy_net, action_net, [tanh]."""

    def __init__(
        self,
        policy_net: nn.Module,
        action_net: nn.Module,
        squash: bool,
        obs_mean: np.ndarray,
        obs_std: np.ndarray,
        obs_clip: float,
        normalize: bool,
    ) -> None:
        super().__init__()
        self.policy_net = policy_net
        self.action_net = action_net
        self.squash = squash
        self.normalize = normalize
        self.obs_clip = float(obs_clip)
        self.register_buffer("obs_mean", torch.as_tensor(np.asarray(obs_mean, np.float32)))
        self.register_buffer("obs_std", torch.as_tensor(np.asarray(obs_std, np.float32)))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs
        if self.normalize:
            x = ((x - self.obs_mean) / self.obs_std).clamp(-self.obs_clip, self.obs_clip)
        a = self.action_net(self.policy_net(x))
        if self.squash:
            a = torch.tanh(a)
        return a  # SB3's predict clips Box actions to [-1, 1]: ActionToCommand and actions() do


class ExportedPolicy(nn.Module):
    """obs [..., obs_size] -> actuator commands [..., 4]; `actions(obs)` gives the [-1, 1] actions."""

    def __init__(self, core: nn.Module, meta: dict[str, Any]) -> None:
        super().__init__()
        self.core = core
        self.to_command = ActionToCommand(meta)
        self.kind = str(meta["kind"])
        self.obs_size = int(meta["obs_size"])
        self.obs_names = [str(name) for name, _ in meta["obs_fields"]]
        self.obs_sizes = [int(n) for _, n in meta["obs_fields"]]
        self.obs_scale = [float(v) for v in meta["obs_scale"]]
        self.action_names = [str(a) for a in meta["actions"]]
        self.command_names = [str(c) for c in meta["commands"]]
        self.torque_limit = float(meta["torque_limit"])
        self.leg_mid = float(meta["leg_mid"])
        self.leg_half = float(meta["leg_half"])
        self.ctrl_dt = float(meta["ctrl_dt"])
        self.meta_json = _meta_json(meta)

    @torch.jit.export
    def actions(self, obs: torch.Tensor) -> torch.Tensor:
        """[-1, 1] actions (order action_names), clipped as the envs clip them."""
        if obs.size(-1) != self.obs_size:
            raise ValueError(
                f"twowheel policy: expected observations [..., {self.obs_size}], got {obs.shape}"
            )
        return self.core(obs.to(torch.float32)).clamp(-1.0, 1.0)

    @torch.jit.export
    def metadata(self) -> str:
        """The metadata JSON (the same as the file's meta.json and <path>.json)."""
        return self.meta_json

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.size(-1) != self.obs_size:
            raise ValueError(
                f"twowheel policy: expected observations [..., {self.obs_size}], got {obs.shape}"
            )
        return self.to_command(self.core(obs.to(torch.float32)))


# ------------------------------------------------------------------------------------ writing


def _save(
    core: nn.Module, meta: dict[str, Any], path: str | os.PathLike, wrapper: type[nn.Module] | None = None
) -> dict[str, Any]:
    """Script `core` + scaling (in `wrapper`, default ExportedPolicy), check it loads back, write
    `path` and `<path>.json` atomically."""
    meta = _check_meta(dict(meta), "meta")
    core = core.float().eval().requires_grad_(False)
    module = (wrapper or ExportedPolicy)(core, meta).eval()
    try:
        scripted = torch.jit.script(module)
    except Exception as e:  # a source module torch cannot script
        raise ExportError(f"{meta['kind']}: cannot script the policy: {str(e).splitlines()[0]}") from e
    try:
        text = _meta_json(meta)
    except (TypeError, ValueError) as e:
        raise ExportError(f"meta: not JSON-serializable ({e})") from None
    path = Path(path)
    with atomic.replacing(path) as tmp:
        torch.jit.save(scripted, str(tmp), _extra_files={META_FILE: text})
        try:
            _, back = load_exported(tmp)  # the file we hand out must pass our own check
        except ExportError as e:
            raise ExportError(str(e).replace(str(tmp), str(path))) from None
        if back != meta:
            raise ExportError(f"{path}: metadata did not survive the round trip")
    atomic.write(str(path) + ".json", text + "\n")  # the human-readable copy of the metadata
    return meta


def _sequential(layers: list[tuple[np.ndarray, np.ndarray]], activation: type[nn.Module]) -> nn.Sequential:
    """Dense layers given as (kernel [in, out], bias [out]) with `activation` between them."""
    mods: list[nn.Module] = []
    for i, (kernel, bias) in enumerate(layers):
        k = np.asarray(kernel, np.float32)
        lin = nn.Linear(k.shape[0], k.shape[1])
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(k.T)))
            lin.bias.copy_(torch.from_numpy(np.asarray(bias, np.float32)))
        mods.append(lin)
        if i < len(layers) - 1:
            mods.append(activation())
    return nn.Sequential(*mods)


def export_brax(params_numpy: Any, hp: Any, path: str | os.PathLike, meta: dict[str, Any]) -> dict[str, Any]:
    """Write a Brax-PPO policy: `params_numpy` is train.brax_ppo's numpy params (or policy_to_numpy's
    description, or brax's params tuple); `hp` gives normalize_observations / policy_hidden (may be
    None with a description). Returns the metadata written."""
    meta = _check_meta({**meta, "kind": "brax_ppo"})
    if isinstance(params_numpy, dict) and "layers" in params_numpy:
        desc = params_numpy
    else:
        from twowheel.train.brax_ppo import policy_to_numpy

        desc = policy_to_numpy(params_numpy, normalize=bool(getattr(hp, "normalize_observations", True)))
    act = getattr(desc.get("activation"), "lower", lambda: None)()
    if act not in _ACTIVATIONS:
        raise ExportError(f"brax: unsupported activation {desc.get('activation')!r}")
    if desc.get("action", "tanh(out[..., :act_size])") != "tanh(out[..., :act_size])":
        raise ExportError(f"brax: unsupported action read-out {desc.get('action')!r}")
    act_size = int(desc["act_size"])
    layers = [(np.asarray(lay["kernel"]), np.asarray(lay["bias"])) for lay in desc["layers"]]
    if len(layers) < 1 or layers[-1][0].shape[1] != 2 * act_size:
        raise ExportError(f"brax: the last layer must have 2 * act_size = {2 * act_size} outputs")
    for (k0, _), (k1, _) in zip(layers, layers[1:]):
        if k0.shape[1] != k1.shape[0]:
            raise ExportError(f"brax: layer shapes {k0.shape} -> {k1.shape} do not chain")
    hidden = [int(k.shape[1]) for k, _ in layers[:-1]]
    want = getattr(hp, "policy_hidden", None)
    if want is not None and list(want) != hidden:
        raise ExportError(f"brax: params have hidden layers {hidden}, hp.policy_hidden is {list(want)}")
    obs_size = meta["obs_size"]
    mean, std = np.asarray(desc["obs_mean"], np.float32), np.asarray(desc["obs_std"], np.float32)
    if layers[0][0].shape[0] != obs_size or mean.shape != (obs_size,) or std.shape != (obs_size,):
        raise ExportError(
            f"brax: policy takes {layers[0][0].shape[0]} observations (normalizer {mean.shape}), "
            f"the task has {obs_size}"
        )
    if act_size != 4:
        raise ExportError(f"brax: policy has {act_size} actions, the task has 4")
    # keep only the loc half of the last layer: the deterministic action is tanh(loc)
    k, b = layers[-1]
    layers[-1] = (k[:, :act_size], b[:act_size])
    core = BraxMLP(mean, std, _sequential(layers, _ACTIVATIONS[act]))
    network = {
        "hidden": hidden,
        "activation": act,
        "normalize_observations": bool(
            getattr(hp, "normalize_observations", np.any(std != 1) or np.any(mean))
        ),
    }
    return _save(core, {**meta, "network": network}, path)


def export_sb3(
    model: Any, path: str | os.PathLike, meta: dict[str, Any], *, vec_normalize: Any = None
) -> dict[str, Any]:
    """Write an SB3 on-policy model's deterministic policy (PPO/A2C 'MlpPolicy' on a flat Box).

    `vec_normalize`: the VecNormalize wrapper the model was trained behind, if any; its observation
    statistics go into the file (reward normalization plays no part in acting).
    """
    import copy

    meta = _check_meta({**meta, "kind": "sb3_ppo"})
    policy = getattr(model, "policy", model)
    obs_space, act_space = getattr(policy, "observation_space", None), getattr(policy, "action_space", None)
    shape = getattr(obs_space, "shape", None)
    if shape != (meta["obs_size"],):
        raise ExportError(f"sb3: observation space {shape} is not the task's ({meta['obs_size']},)")
    if getattr(act_space, "shape", None) != (4,) or not (
        np.all(np.asarray(act_space.low) == -1.0) and np.all(np.asarray(act_space.high) == 1.0)
    ):
        raise ExportError(f"sb3: action space must be Box(-1, 1, (4,)), got {act_space}")
    extractor = getattr(policy, "pi_features_extractor", None) or getattr(policy, "features_extractor", None)
    if type(extractor).__name__ != "FlattenExtractor":
        raise ExportError(f"sb3: only FlattenExtractor is supported, got {type(extractor).__name__}")
    dist = type(getattr(policy, "action_dist", None)).__name__
    if dist not in ("DiagGaussianDistribution", "StateDependentNoiseDistribution"):
        raise ExportError(f"sb3: unsupported action distribution {dist}")
    policy_net = copy.deepcopy(policy.mlp_extractor.policy_net).cpu()
    action_net = copy.deepcopy(policy.action_net).cpu()
    for mod in [*policy_net.modules(), *action_net.modules()]:
        if not type(mod).__module__.startswith("torch.nn"):
            raise ExportError(f"sb3: policy layer {type(mod).__name__} is not a torch.nn layer")
    squash = bool(getattr(policy, "squash_output", False))
    n = int(meta["obs_size"])
    mean, std, clip, norm = np.zeros(n), np.ones(n), 3.0e38, False
    if vec_normalize is not None and getattr(vec_normalize, "norm_obs", True):
        rms = vec_normalize.obs_rms
        mean = np.asarray(rms.mean, np.float64)
        std = np.sqrt(np.asarray(rms.var, np.float64) + float(vec_normalize.epsilon))
        clip, norm = float(vec_normalize.clip_obs), True
        if mean.shape != (n,):
            raise ExportError(f"sb3: VecNormalize statistics have shape {mean.shape}, expected ({n},)")
    core = SB3Actor(policy_net, action_net, squash, mean, std, clip, norm)
    arch = [int(m.out_features) for m in policy_net.modules() if isinstance(m, nn.Linear)]
    acts = sorted(
        {type(m).__name__ for m in policy_net.modules() if not isinstance(m, (nn.Linear, nn.Sequential))}
    )
    network = {"hidden": arch, "activation": acts, "squash_output": squash, "vec_normalize": norm}
    return _save(core, {**meta, "network": network}, path)


def export_lqr(policy: Any, path: str | os.PathLike, meta: dict[str, Any]) -> dict[str, Any]:
    """Write train.estimator.FilteredLQR (`lqr`) or train.lqr.LQRPolicy (`lqr-raw`) as a torch module."""
    from twowheel.train import lqr_torch

    meta = _check_meta({**meta, "kind": "lqr"})
    fields = [(str(name), int(size)) for name, size in meta["obs_fields"]]
    need = {"gravity", "gyro", "wheel_speed", "leg_pos", "pos_error", "heading_error", "command"}
    if not need <= {name for name, _ in fields}:
        raise ExportError(f"lqr: the observation lacks {sorted(need - {n for n, _ in fields})}")
    filtered = hasattr(policy, "lqr")
    lqr = policy.lqr if filtered else policy
    if len(np.asarray(lqr.obs_scale)) != meta["obs_size"]:
        raise ExportError(f"lqr: obs_scale has {len(lqr.obs_scale)} entries, the task {meta['obs_size']}")
    sched = lqr.schedule
    network = {
        "legs": [float(v) for v in sched.legs],
        "gains": np.asarray(sched.gains).tolist(),
        "max_action": float(lqr.max_action),
        "design_dt": float(sched.dt),
        "estimator": filtered,
    }
    if filtered:
        core = lqr_torch.FilteredLQRModule(policy, fields)
        network["leg_offset"] = float(policy.leg_offset)
        return _save(core, {**meta, "network": network}, path, lqr_torch.StatefulExportedPolicy)
    return _save(lqr_torch.LQRModule(lqr, fields), {**meta, "network": network}, path)


def export_controller(
    kind: str,
    obj: Any,
    path: str | os.PathLike,
    *,
    ctrl_dt: float,
    spec: Any,
    hp: Any = None,
    checkpoint_step: int | None = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """Export `obj` of controller `kind` ('brax_ppo'/'brax', 'sb3_ppo'/'sb3', 'lqr') for `spec`.

    brax: obj = numpy params (train.brax_ppo) or a policy_to_numpy description, with `hp`;
    sb3: obj = the SB3 model (kwargs: vec_normalize); lqr: obj = train.lqr.LQRPolicy.
    `checkpoint_step`: the env step of the run's checkpoint it comes from, kept in the metadata.
    Writes `path` and `<path>.json` (only once everything checked out); returns the metadata.
    """
    name = _ALIASES.get(str(kind).lower())
    if name is None:
        raise ExportError(f"unknown controller kind {kind!r} (known: {', '.join(KINDS)})")
    source = {} if checkpoint_step is None else {"checkpoint_step": int(checkpoint_step)}
    meta = make_meta(spec, ctrl_dt=ctrl_dt, kind=name, **source)
    if name == "brax_ppo":
        return export_brax(obj, hp, path, meta)
    if name == "sb3_ppo":
        return export_sb3(obj, path, meta, **kwargs)
    return export_lqr(obj, path, meta)


# ------------------------------------------------------------------------------------ reading


def _first_line(e: BaseException) -> str:
    """The first sentence of an exception's message, whole words up to about 160 characters."""
    lines = str(e).strip().splitlines()
    sentence = lines[0].split(". ")[0].rstrip(".") if lines else type(e).__name__
    return sentence if len(sentence) <= 160 else sentence[:157].rsplit(" ", 1)[0] + " ..."


def load_exported(path: str | os.PathLike, *, check_task: bool = True) -> tuple[torch.jit.ScriptModule, dict]:
    """(module, meta) of an exported twowheel policy; ExportError (one line) for anything else.

    With `check_task`, the observation layout must be envs.task's (imports envs, hence mujoco).
    """
    p = Path(path)
    if not p.is_file():
        raise ExportError(f"{p}: no such file")
    extra = {META_FILE: ""}
    try:
        module = torch.jit.load(str(p), map_location="cpu", _extra_files=extra)
    except Exception as e:
        raise ExportError(f"{p}: not a TorchScript file ({_first_line(e)})") from None
    text = extra[META_FILE]
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    if not text and hasattr(module, "meta_json"):
        text = str(module.meta_json)
    if not text:
        raise ExportError(
            f"{p}: TorchScript file without twowheel metadata ({META_FILE}); not a twowheel policy"
        )
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as e:
        raise ExportError(f"{p}: damaged metadata {META_FILE} ({e})") from None
    _check_meta(meta, str(p))
    if check_task:
        from twowheel.envs.task import OBS_FIELDS, OBS_SIZE

        fields = [[name, n] for name, n in OBS_FIELDS]
        if meta["obs_size"] != OBS_SIZE or meta["obs_fields"] != fields:
            raise ExportError(
                f"{p}: policy takes {meta['obs_size']} observations "
                f"({', '.join(f'{a}:{b}' for a, b in meta['obs_fields'])}), the task gives {OBS_SIZE} "
                f"({', '.join(f'{a}:{b}' for a, b in fields)})"
            )
    try:
        with torch.no_grad():
            out = module(torch.zeros(1, meta["obs_size"]))
    except Exception as e:
        raise ExportError(
            f"{p}: policy fails on a [1, {meta['obs_size']}] observation ({_first_line(e)})"
        ) from None
    if tuple(out.shape) != (1, len(meta["commands"])):
        raise ExportError(
            f"{p}: policy returns shape {tuple(out.shape)}, expected (1, {len(meta['commands'])})"
        )
    if hasattr(module, "reset"):  # a policy with state (the LQR's estimator) forgets the check
        module.reset()
    return module, meta


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The metadata of an exported file, from `<path>.json` if present, else from the file itself."""
    side = Path(str(path) + ".json")
    if side.is_file():
        try:
            return _check_meta(json.loads(side.read_text()), str(side))
        except json.JSONDecodeError as e:
            raise ExportError(f"{side}: not JSON ({e})") from None
    return load_exported(path, check_task=False)[1]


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
