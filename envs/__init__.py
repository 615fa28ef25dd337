"""twowheel environments: the robot, its analytic model, and its tasks on MJX and C MuJoCo.

`envs.make(task, **overrides)` builds the MJX env (brax Env API); importing this package
registers the Gymnasium twins `TwoWheel-Balance-v0` and `TwoWheel-Drive-v0` (C MuJoCo).
Nothing here imports jax until an MJX env is made.
"""

from __future__ import annotations

import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose otherwise

import gymnasium  # noqa: E402

from twowheel.envs import robot  # noqa: E402
from twowheel.envs.tasks import balance, common, drive  # noqa: E402

TASKS = {"balance": balance, "drive": drive}


def default_config(task: str) -> dict:
    """The task's default env config (a fresh copy)."""
    if task not in TASKS:
        raise KeyError(f"unknown task {task!r}; known: {', '.join(TASKS)}")
    return copy.deepcopy(TASKS[task].default_config())


def config_problem(cfg: dict) -> tuple[str, str] | None:
    """The first out-of-range or inconsistent value of a resolved env config: (key, message) or None."""
    model = robot.load_model()
    return common.config_problem(cfg, float(model.opt.timestep), robot.leg_range(model))


def resolve_config(task: str, overrides: dict) -> dict:
    """Defaults with `overrides` merged in (nested dicts merge); unknown keys raise KeyError."""
    cfg = default_config(task)
    for key, value in overrides.items():
        if key not in cfg:
            raise KeyError(f"unknown env key {key!r} for task {task!r}")
        if isinstance(cfg[key], dict) and isinstance(value, dict):
            unknown = set(value) - set(cfg[key])
            if unknown:
                raise KeyError(f"unknown env key {key}.{sorted(unknown)[0]} for task {task!r}")
            cfg[key] = {**cfg[key], **value}
        else:
            cfg[key] = value
    return cfg


def make(task: str, **overrides):
    """The MJX env of `task` (brax Env API), with env config `overrides`."""
    from twowheel.envs.mjx_env import TwoWheelEnv  # lazy: jax loads when an MJX env is made

    return TwoWheelEnv(resolve_config(task, overrides))


for _task in TASKS:
    gymnasium.register(
        id=f"TwoWheel-{_task.capitalize()}-v0",
        entry_point="twowheel.envs.gym_env:TwoWheelGymEnv",
        kwargs={"task_name": _task},
        max_episode_steps=round(
            TASKS[_task].default_config()["episode_s"] / TASKS[_task].default_config()["ctrl_dt"]
        ),
    )
