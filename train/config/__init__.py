"""Layer 0: YAML -> typed, validated training config (see configs/ for commented examples).

    cfg = load_config("configs/balance.yaml", ["train.num_envs=256", "env.push_interval_s=2.0"])

Every key, from the file or from a KEY=VALUE override, is checked before anything heavy is imported
(no jax, brax or MJX here): unknown keys (with the closest known key), wrong types, impossible values
and batch sizes the trainers would reject. A problem raises `ConfigError` with one line that names
the file (or the override) and the key. The `env` section is checked against the task's defaults
(`envs.default_config(task)`) and resolved here, once, into the `EnvConfig` the envs take
(`Config.env`); `dump_config` writes it out in full, so the file reruns the run: `load_config(saved) == cfg`.
Each algorithm's `train` schema, its defaults and its own checks, is in train/config/registry.py.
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

from ... import envs
from . import registry, yaml_io

# the `train` schemas and the in-loop laws live in the registry; config's importers find them here too
from .registry import IN_LOOP_LAWS, SB3PPO, BraxPPO  # noqa: F401
from .validate import (
    ConfigError,
    Context,
    check_field,
    choices_of,
    dotted,
    is_int,
    is_number,
    nonfinite,
    nonneg,
    one_of,
    plain,
    positive,
    required_one_of,
    show,
)

ALGOS = tuple(registry.ALGOS)
ALL_SUITES = "all"  # the suite of every suite (`twowheel eval --suite all`)
LENGTH_KEYS = tuple(f"train.{a.length_key}" for a in registry.ALGOS.values())  # the keys --resume may change


def eval_suites() -> tuple[str, ...]:
    """The suites a run's final evaluation may run: the registered tasks' (envs/tasks/), or all."""
    return (*envs.tasks.suites(), ALL_SUITES)


@dataclass(frozen=True)
class Eval:
    """The evaluation run at the end of training."""

    episodes: int = positive(16)  # episodes per scenario
    # a registered task's suite, or all; where a config names none, its task's own (the first it gives)
    suite: str = one_of(envs.tasks.get(envs.tasks.DEFAULT).own_suite, eval_suites)
    sim: str = one_of("mjx", "mjx", "mujoco")  # mjx compiles, then runs fast; mujoco (C) needs no compile


@dataclass(frozen=True, kw_only=True)
class Config:
    """One training run: task, algorithm and its settings, env overrides, evaluation, checkpoints."""

    task: str = required_one_of(envs.tasks.names)  # a registered task (envs/tasks/)
    algo: str = required_one_of(*ALGOS)  # which trainer; picks the `train` schema
    seed: int = nonneg(0)
    env: envs.EnvConfig  # the task's env config, resolved: defaults merged with the file's overrides
    train: Any  # the algorithm's schema: registry.ALGOS[algo].schema (BraxPPO, SB3PPO)
    eval: Eval = field(default_factory=Eval)
    checkpoint_every: int = positive(1_000_000)  # env steps between checkpoints
    keep_checkpoints: int = positive(3)  # complete checkpoints kept in ckpt/, newest first

    @property
    def timesteps(self) -> int:
        """Training length in env steps, whichever the algorithm."""
        return getattr(self.train, registry.algo(self.algo).length_key)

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


def dump_config(cfg: Config) -> str:
    """The fully resolved config as YAML text; a file of it loads back equal: `load_config(path) == cfg`."""
    return (
        "# Fully resolved config written by `twowheel train`; `twowheel train <this file>` reruns it.\n"
        + yaml.dump(cfg.to_dict(), Dumper=yaml_io.Dumper, sort_keys=False, width=100)
    )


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
            ctx.fail((key,), f"missing; one of {', '.join(choices_of(top[key]))}")
    scalars = ("task", "algo", "seed", "checkpoint_every", "keep_checkpoints")
    values = {k: check_field(Config, top[k], raw[k], (k,), ctx) for k in scalars if k in raw}
    train = _section(registry.algo(values["algo"]).schema, raw.get("train"), ("train",), ctx)
    train.check(ctx)  # what the trainer asserts or would ignore: refused in a second, not a compile
    evaluation = _section(Eval, raw.get("eval"), ("eval",), ctx)
    if "suite" not in (raw.get("eval") or {}):  # a run is judged on its task's own suite
        evaluation = dataclasses.replace(evaluation, suite=envs.tasks.get(values["task"]).own_suite)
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
            other = [n for n, a in registry.ALGOS.items() if path == ("train",) and key in _names(a.schema)]
            hint = f" (did you mean {near[0]}?)" if near else f" (a key of algo {other[0]})" if other else ""
            ctx.fail((*path, key), f"unknown key{note}{hint}")


def _names(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _schema_paths() -> list[tuple[str, ...]]:
    paths = [(f.name,) for f in dataclasses.fields(Config)]
    schemas = [a.schema for a in registry.ALGOS.values()]
    for section, classes in (("train", schemas), ("eval", [Eval])):
        paths += [(section, f.name) for cls in classes for f in dataclasses.fields(cls)]
    return paths


def _section(cls, raw: Any, path: tuple[str, ...], ctx: Context):
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        ctx.fail(path, f"must be a mapping, got {show(raw)}")
    known = {f.name: f for f in dataclasses.fields(cls)}
    algo = next((n for n, a in registry.ALGOS.items() if a.schema is cls), None)
    _refuse_unknown(raw, known, path, ctx, f" for algo {algo}" if algo else "")
    return cls(**{k: check_field(cls, known[k], v, (*path, k), ctx) for k, v in raw.items()})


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
