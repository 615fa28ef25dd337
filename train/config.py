"""YAML -> typed, validated training config (see configs/ for commented examples).

    cfg = load_config("configs/balance.yaml", ["train.num_envs=256", "env.push_interval_s=2.0"])

Every key, from the file or from a KEY=VALUE override, is checked before anything heavy is imported
(no jax, brax or MJX here): unknown keys (with the closest known key), wrong types, impossible values
and batch sizes the trainers would reject. A problem raises `ConfigError` with one line that names
the file (or the override) and the key. The `env` section is checked against the task's defaults
(`envs.default_config(task)`) and resolved here, once, into the `EnvConfig` the envs take
(`Config.env`); `save_config` writes it out in full, so the file reruns the run: `load_config(saved) == cfg`.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from twowheel import envs
from twowheel.train.runs import atomic, yaml_io
from twowheel.train.validate import (
    ConfigError,
    Context,
    check_evals,
    check_field,
    dotted,
    is_int,
    is_number,
    nonfinite,
    plain,
    show,
)

TASKS = ("balance", "drive")
ALGOS = ("brax_ppo", "sb3_ppo")
SUITES = ("balance", "drive", "terrain", "all")
IN_LOOP_LAWS = ("lqr-planar", "lqr")  # train/control/in_loop.py; the first is the default
LENGTH_KEYS = ("train.num_timesteps", "train.total_timesteps")  # the keys --resume may change
MAX_OBS_HISTORY = 50  # frames: one second of control steps at 50 Hz


# Field constraints live next to the fields: positive(4096) is "a default of 4096, must be > 0".
def positive(default):
    return field(default=default, metadata={"check": "positive"})


def nonneg(default):
    return field(default=default, metadata={"check": "nonneg"})


def unit(default):
    return field(default=default, metadata={"check": "unit"})


def one_of(default, *choices):
    return field(default=default, metadata={"choices": choices})


def required_one_of(*choices):
    return field(metadata={"choices": choices})


@dataclass(frozen=True)
class BraxPPO:
    """Brax PPO on the MJX env (arguments of brax.training.agents.ppo.train); sized for one GPU."""

    num_timesteps: int = positive(50_000_000)  # env steps in total
    num_envs: int = positive(4096)  # parallel MJX envs
    batch_size: int = positive(1024)  # envs per minibatch (x unroll_length steps each)
    num_minibatches: int = positive(16)  # minibatches per update
    unroll_length: int = positive(20)  # env steps per rollout segment
    num_updates_per_batch: int = positive(4)  # passes (epochs) over each batch
    learning_rate: float = positive(3e-4)
    entropy_cost: float = nonneg(1e-3)
    discounting: float = unit(0.97)  # gamma, per control step
    gae_lambda: float = unit(0.95)
    clipping_epsilon: float = positive(0.2)
    reward_scaling: float = positive(1.0)
    normalize_observations: bool = True
    max_grad_norm: float = positive(1.0)
    policy_hidden: tuple[int, ...] = positive((128, 128, 128, 128))
    value_hidden: tuple[int, ...] = positive((256, 256, 256, 256, 256))
    num_evals: int = positive(10)  # evaluations over the run (brax's progress points)
    # false: no evaluator (its episode-long unroll is about a third of a launch's compile); progress
    # then comes from the episodes the training rollouts finished (stochastic policy, as SB3's)
    run_evals: bool = True
    num_eval_envs: int = positive(128)  # envs of brax's evaluator, one episode each (run_evals)
    # true: an asymmetric actor-critic; the value net sees the true state and the episode's hidden
    # draws (envs.transition.privileged), the policy the noisy sensors as before
    privileged_critic: bool = False
    # observation frames the policy sees, the current one included (1: the current alone). The env's
    # observation holds the last action, so the frames are an observation-and-action history; the
    # exported policy keeps it as its state (train/control/mlp_torch.py HistoryMLP). SB3 PPO has no such key.
    obs_history: int = positive(1)
    # true: the policy also sees in_loop_law's Kalman estimate, filtered with the env (control/in_loop.py)
    estimate_obs: bool = False
    # > 0: residual PPO on in_loop_law: the env gets clip(law + residual_scale * policy, -1, 1), and
    # the policy's output layer starts at zero, so the untrained policy is the law (0: plain PPO)
    residual_scale: float = nonneg(0.0)
    # the classical law in the loop of estimate_obs and residual_scale: the planar one (its legs
    # held), or the full model's (its legs hold roll and height too)
    in_loop_law: str = one_of(IN_LOOP_LAWS[0], *IN_LOOP_LAWS)
    episode_length: int = positive(1000)  # env steps per episode
    action_repeat: int = positive(1)


@dataclass(frozen=True)
class SB3PPO:
    """stable-baselines3 PPO on the Gymnasium env over C MuJoCo (arguments of sb3.PPO); CPU-sized."""

    total_timesteps: int = positive(1_000_000)  # env steps in total
    n_envs: int = positive(8)  # parallel Gymnasium envs
    n_steps: int = positive(512)  # steps per env per rollout
    batch_size: int = positive(512)  # minibatch size
    n_epochs: int = positive(10)
    learning_rate: float = positive(3e-4)
    gamma: float = unit(0.99)
    gae_lambda: float = unit(0.95)
    ent_coef: float = nonneg(0.0)
    clip_range: float = positive(0.2)
    max_grad_norm: float = positive(0.5)
    net_arch: tuple[int, ...] = positive((64, 64))  # hidden layers of policy and value nets
    log_every: int = positive(10_000)  # env steps between metrics.jsonl lines
    estimate_obs: bool = False  # as BraxPPO's: the law's estimate beside the observation
    residual_scale: float = nonneg(0.0)  # as BraxPPO's: residual PPO on the law (action_net starts at zero)
    in_loop_law: str = one_of(IN_LOOP_LAWS[0], *IN_LOOP_LAWS)  # as BraxPPO's


@dataclass(frozen=True)
class Eval:
    """The evaluation run at the end of training."""

    episodes: int = positive(16)  # episodes per scenario
    suite: str = one_of("balance", *SUITES)
    sim: str = one_of("mjx", "mjx", "mujoco")  # mjx compiles, then runs fast; mujoco (C) needs no compile


TRAIN = {"brax_ppo": BraxPPO, "sb3_ppo": SB3PPO}


@dataclass(frozen=True, kw_only=True)
class Config:
    """One training run: task, algorithm and its settings, env overrides, evaluation, checkpoints."""

    task: str = required_one_of(*TASKS)  # env task name
    algo: str = required_one_of(*ALGOS)  # which trainer; picks the `train` schema
    seed: int = nonneg(0)
    env: envs.EnvConfig  # the task's env config, resolved: defaults merged with the file's overrides
    train: BraxPPO | SB3PPO
    eval: Eval = field(default_factory=Eval)
    checkpoint_every: int = positive(1_000_000)  # env steps between checkpoints
    keep_checkpoints: int = positive(3)  # complete checkpoints kept in ckpt/, newest first

    @property
    def timesteps(self) -> int:
        """Training length in env steps, whichever the algorithm."""
        return self.train.num_timesteps if isinstance(self.train, BraxPPO) else self.train.total_timesteps

    def to_dict(self) -> dict:
        """Plain YAML-able dict (tuples as lists), keys in schema order; env without its task (the run's)."""
        return {**plain(dataclasses.asdict(self)), "env": self.env.to_dict()}


def load_config(path: str | Path, overrides: Sequence[str] = ()) -> Config:
    """The fully resolved, validated config of a YAML file with KEY=VALUE overrides.

    Args:
        path: a YAML config (configs/*.yaml, or a run's config.yaml).
        overrides: "train.num_envs=256"-style strings, applied in order.

    Returns:
        A frozen Config; nothing is compiled or written.

    Raises:
        ConfigError: one line naming the file and key, and what is wrong with it.
    """
    ctx = Context(str(path))
    raw = _read(Path(path), ctx)
    for text in overrides:
        _apply_override(raw, text, ctx)
    return _build_config(raw, ctx)


def env_overrides(base: envs.EnvConfig, overrides: Sequence[str]) -> tuple[envs.EnvConfig, dict]:
    """(`base` with env-field overrides such as "obs_noise.gyro=0.1", the overrides as data), checked
    as `train`'s `env.*` overrides are; ConfigError (one line) names a bad one."""
    ctx, raw = Context("--env"), {"env": {}}
    try:
        for text in overrides:
            _apply_override(raw, "env." + text.strip(), ctx)
        return _resolve_env(base.task, raw["env"], ctx, base.to_dict()), raw["env"]
    except ConfigError as e:  # the user wrote `--env KEY=VALUE`: name it so
        raise ConfigError(str(e).replace("override env.", "--env ", 1)) from None


def save_config(cfg: Config, path: str | Path) -> None:
    """Write the fully resolved config as YAML (atomically); `load_config(path) == cfg`."""
    path = Path(path)
    text = (
        "# Fully resolved config written by `twowheel train`; `twowheel train <this file>` reruns it.\n"
        + yaml.dump(cfg.to_dict(), Dumper=yaml_io.Dumper, sort_keys=False, width=100)
    )
    atomic.write(path, text)


# --- reading -------------------------------------------------------------------------------------


def _read(path: Path, ctx: Context) -> dict:
    if not path.exists():
        near = difflib.get_close_matches(path.name, [p.name for p in path.parent.glob("*.yaml")], n=1)
        hint = f" (did you mean {path.parent / near[0]}?)" if near else ""
        ctx.fail((), f"no such config file{hint}")
    try:
        size = path.stat().st_size
        if size > yaml_io.MAX_BYTES:  # refused unread: a config is a few KB
            ctx.fail((), f"{size:,d} bytes; a config is at most {yaml_io.MAX_BYTES:,d}")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        ctx.fail((), f"cannot read: {getattr(e, 'strerror', None) or e}")
    try:
        raw = yaml_io.parse(text)
    except yaml.YAMLError as e:
        ctx.fail((), f"YAML syntax error at {yaml_io.problem(e)}")
    if not isinstance(raw, dict):
        got = "an empty file" if raw is None else f"a {type(raw).__name__}"
        ctx.fail((), f"the top level must be a mapping (task: ..., algo: ...), got {got}")
    return raw


_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def _apply_override(raw: dict, text: str, ctx: Context) -> None:
    key, eq, value = text.partition("=")
    key = key.strip()
    if not eq or not _KEY.match(key):
        raise ConfigError(f"override {text!r}: expected KEY=VALUE with a dotted key, e.g. train.num_envs=256")
    try:
        parsed = yaml_io.parse(value)
    except yaml.YAMLError as e:
        raise ConfigError(f"override {text}: VALUE is not valid YAML ({yaml_io.problem(e)})") from None
    path = tuple(key.split("."))
    node = raw
    for i, part in enumerate(path[:-1]):
        child = node.get(part)
        if child is None:  # a section the file leaves out: this override made it
            child = node[part] = {}
            ctx.overrides.append((path[: i + 1], path, text))
        elif not isinstance(child, dict):
            ctx.fail(path[: i + 1], f"must be a mapping to set {key}, got {show(child)}")
        node = child
    node[path[-1]] = parsed
    ctx.overrides.append((path, path, text))


# --- validation ----------------------------------------------------------------------------------


def _build_config(raw: dict, ctx: Context) -> Config:
    top = {f.name: f for f in dataclasses.fields(Config)}
    _refuse_unknown(raw, top, (), ctx)
    for key in ("task", "algo"):
        if key not in raw:
            ctx.fail((key,), f"missing; one of {', '.join(top[key].metadata['choices'])}")
    scalars = ("task", "algo", "seed", "checkpoint_every", "keep_checkpoints")
    values = {k: check_field(Config, top[k], raw[k], (k,), ctx) for k in scalars if k in raw}
    train = _section(TRAIN[values["algo"]], raw.get("train"), ("train",), ctx)
    _check_train(train, ctx)
    check_evals(train, ctx)
    evaluation = _section(Eval, raw.get("eval"), ("eval",), ctx)
    env = _resolve_env(values["task"], raw.get("env"), ctx)
    return Config(**values, env=env, train=train, eval=evaluation)


def _refuse_unknown(raw: dict, known: dict, path: tuple[str, ...], ctx: Context, note: str = "") -> None:
    for key in raw:
        if not isinstance(key, str):
            ctx.fail(path, f"keys must be strings, got {show(key)}")
        if key not in known:
            near = difflib.get_close_matches(key, list(known), n=1)
            if not near and not path:  # a section's key at the top level: suggest the section
                near = [dotted(p) for p in _schema_paths() if p[-1] == key][:1]
            elif near:
                near = [dotted((*path, near[0]))]
            other = [a for a, c in TRAIN.items() if path == ("train",) and key in _names(c)]
            hint = f" (did you mean {near[0]}?)" if near else f" (a key of algo {other[0]})" if other else ""
            ctx.fail((*path, key), f"unknown key{note}{hint}")


def _names(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _schema_paths() -> list[tuple[str, ...]]:
    paths = [(f.name,) for f in dataclasses.fields(Config)]
    for section, classes in (("train", TRAIN.values()), ("eval", [Eval])):
        paths += [(section, f.name) for cls in classes for f in dataclasses.fields(cls)]
    return paths


def _section(cls, raw: Any, path: tuple[str, ...], ctx: Context):
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        ctx.fail(path, f"must be a mapping, got {show(raw)}")
    known = {f.name: f for f in dataclasses.fields(cls)}
    algo = {c: name for name, c in TRAIN.items()}.get(cls)
    _refuse_unknown(raw, known, path, ctx, f" for algo {algo}" if algo else "")
    return cls(**{k: check_field(cls, known[k], v, (*path, k), ctx) for k, v in raw.items()})


def _check_train(train: BraxPPO | SB3PPO, ctx: Context) -> None:
    """What the trainers assert (batch arithmetic) or would ignore: refused in a second, not a compile."""
    if isinstance(train, SB3PPO) and train.batch_size < 2:  # SB3 normalizes advantages per minibatch
        ctx.fail(("train", "batch_size"), f"must be at least 2 (SB3 asserts it), got {train.batch_size}")
    if isinstance(train, BraxPPO) and train.obs_history > MAX_OBS_HISTORY:
        ctx.fail(("train", "obs_history"), f"must be at most {MAX_OBS_HISTORY}, got {train.obs_history}")
    if train.in_loop_law != IN_LOOP_LAWS[0] and not (train.estimate_obs or train.residual_scale):
        ctx.fail(("train", "in_loop_law"), "has no use without train.estimate_obs or train.residual_scale")
    if isinstance(train, BraxPPO):
        keys = ("batch_size", "num_minibatches", "num_envs")
        b, m, n = (getattr(train, k) for k in keys)
        bad = b * m % n != 0
        msg = f"batch_size * num_minibatches ({b} * {m} = {b * m}) must be a multiple of num_envs ({n})"
    else:
        keys = ("n_steps", "n_envs", "batch_size")
        s, n, b = (getattr(train, k) for k in keys)
        bad = s * n % b != 0
        msg = f"n_steps * n_envs ({s} * {n} = {s * n}) must be a multiple of batch_size ({b})"
    if bad:
        paths = [("train", k) for k in keys]
        path = next((p for p in paths if ctx.from_override(p)), paths[0])
        ctx.fail(path, msg)


def _resolve_env(task: str, raw: Any, ctx: Context, base: dict | None = None) -> envs.EnvConfig:
    """The env section, type-checked against `base` (the task's defaults), resolved and range-checked."""
    base = envs.default_config(task).to_dict() if base is None else base
    checked = _merge_like(base, {} if raw is None else raw, ("env",), ctx)
    env = envs.resolve_config(task, checked)
    problem = envs.config_problem(env)
    if problem is not None:
        ctx.fail(("env", *problem[0].split(".")), problem[1])
    return env


def _merge_like(defaults: dict, raw: Any, path: tuple[str, ...], ctx: Context) -> dict:
    """Defaults with `raw` merged in; every key of `raw` must exist in defaults with a matching type."""
    if not isinstance(raw, dict):
        ctx.fail(path, f"must be a mapping, got {show(raw)}")
    _refuse_unknown(raw, defaults, path, ctx)
    out = copy.deepcopy(defaults)
    for key, value in raw.items():
        out[key] = _like(defaults[key], value, (*path, key), ctx)
    return out


def _like(default: Any, value: Any, path: tuple[str, ...], ctx: Context) -> Any:
    """`value` checked against the type of the env default it replaces (an int is a fine float)."""
    if default is None or (isinstance(default, list) and isinstance(value, list)):
        found = nonfinite(value, path)  # lists of any length or type: finite all the same
        if found is not None:
            ctx.fail(found[0], f"must be a finite number, got {show(found[1])}")
    if default is None:  # no type to go by
        return plain(value)
    if isinstance(default, dict):
        return _merge_like(default, value, path, ctx)
    if isinstance(default, list):
        if not isinstance(value, list):
            ctx.fail(path, f"must be a list like the default {show(default)}, got {show(value)}")
        if len(default) == len(value):
            return [_like(d, v, (*path, f"[{i}]"), ctx) for i, (d, v) in enumerate(zip(default, value))]
        if default and all(type(d) is type(default[0]) for d in default) and not isinstance(default[0], dict):
            return [_like(default[0], v, (*path, f"[{i}]"), ctx) for i, v in enumerate(value)]
        return plain(value)
    if isinstance(default, bool):
        ok, name = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        ok, name = is_int(value), "an int"
    elif isinstance(default, float):
        ok, name = is_number(value), "a number"
        if ok and not math.isfinite(value):
            ctx.fail(path, f"must be a finite number, got {show(value)}")
        value = float(value) if ok else value
    elif isinstance(default, str):
        ok, name = isinstance(value, str), "a string"
    else:
        ok, name = isinstance(value, type(default)), f"a {type(default).__name__}"
    if not ok:
        ctx.fail(path, f"must be {name} like the default {show(default)}, got {show(value)}")
    return value
