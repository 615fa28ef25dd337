"""twowheel environments: the robot, its analytic model, and its tasks on MJX and C MuJoCo.

`envs.resolve_config(task, overrides)` resolves an env config (envs/config.py: EnvConfig), once;
`envs.make(config)` builds the MJX env (brax Env API) from it. Importing this package registers the
tasks (envs/tasks/) and with each its Gymnasium twin on C MuJoCo (`TwoWheel-Balance-v0`,
`TwoWheel-Drive-v0`). Nothing here imports jax until an MJX env is made.

A task is one file: envs/tasks/<name>.py defines `TASK = task.Task(...)` (its default config and
reward scales, reward terms, command sampler, termination and eval scenarios), and
`envs.tasks.register(TASK)` (or, inside the package, an entry in envs/tasks/__init__.py's PACKAGED)
makes it a task of every command: `envs.make(name)`, `task: name` in a config, `--suite` of its suites.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from . import config, robot, tasks
from .config import EnvConfig

_KEYS = {f.name for f in dataclasses.fields(EnvConfig)} - {"task"}  # what overrides may set


def default_config(task: str) -> EnvConfig:
    """The task's default env config (a copy: its groups are dicts); KeyError for an unknown task."""
    return dataclasses.replace(tasks.get(task).config)


def config_problem(cfg: EnvConfig) -> tuple[str, str] | None:
    """The first out-of-range or inconsistent value of an env config: (key, message) or None."""
    model = robot.load_model()
    return config.config_problem(cfg, float(model.opt.timestep), robot.leg_range(model))


def resolve_config(task: str | EnvConfig, overrides: Mapping[str, Any]) -> EnvConfig:
    """An env config: the task's defaults (or a resolved config) with `overrides` merged in.

    Args:
        task: a registered task's name (envs.tasks.names()), or an EnvConfig to start from.
        overrides: field -> value; groups (obs_noise, reward_scales) merge key by key.

    Returns:
        A frozen EnvConfig. A resolved config without overrides comes back as it is: whoever
        holds one passes it on, and nothing resolves it again.

    Raises:
        KeyError: an unknown task or key, named in the message.
    """
    cfg = default_config(task) if isinstance(task, str) else task
    if not overrides:
        return cfg
    changes = {}
    for key, value in overrides.items():
        if key not in _KEYS:
            raise KeyError(f"unknown env key {key!r} for task {cfg.task!r}")
        group = getattr(cfg, key)
        if isinstance(group, Mapping) and isinstance(value, Mapping):
            unknown = set(value) - set(group)
            if unknown:
                raise KeyError(f"unknown env key {key}.{sorted(unknown)[0]} for task {cfg.task!r}")
            value = {**group, **value}
        changes[key] = value
    return dataclasses.replace(cfg, **changes)


def make(task: str | EnvConfig, **overrides):
    """The MJX environment of a task, brax's `Env` API: jit- and vmap-able, one robot per env.

    Args:
        task: a registered task's name, or an EnvConfig that resolve_config returned.
        **overrides: env config fields (envs/config.py), e.g. init_pitch_deg=10.0; groups such as
            obs_noise={"gyro": 0.1} merge key by key.

    Returns:
        A TwoWheelEnv: `reset(rng) -> State`, `step(state, action[4] in [-1, 1]) -> State`,
        `observation_size` (task.OBS_SIZE), `action_size` (4). Each episode draws its own start,
        command, model parameters and latency. brax's `ppo.train(environment=...)` trains it as
        it is; its default wrapping restarts every carried field with the episode, and
        `envs.wrappers.wrap_for_training` (its `wrap_env_fn`) draws a new episode at each reset.

    Raises:
        KeyError: an unknown task or override key. Values are checked by config_problem.
    """
    from .mjx_env import TwoWheelEnv  # lazy: jax loads when an MJX env is made

    return TwoWheelEnv(resolve_config(task, overrides))
