"""The tasks, one file each, and the one registry of them.

A task file (balance.py, drive.py) defines `TASK`, a task.Task: its default env config with its
reward scales, its reward terms, command sampler, termination and eval suites (envs/scenario.py).
Adding a task is one such file, registered: in this package, its module in PACKAGED; from anywhere
else, `tasks.register(TASK)` before the task is used. The registry serves every list of tasks: the
envs (make, default_config, the Gymnasium ids), config validation, the command line's suites, the
eval and the parity check.
"""

from __future__ import annotations

import gymnasium

from ..scenario import Suite
from ..task import Task
from . import balance, drive

PACKAGED = (balance, drive)  # registered in this order: the order of names(), suites() and `--suite all`
DEFAULT = "balance"  # the task of a bare Gymnasium env, the model command and the classical controllers

_TASKS: dict[str, Task] = {}


def gym_id(name: str) -> str:
    """The task's Gymnasium id: stand_tall -> TwoWheel-StandTall-v0."""
    return f"TwoWheel-{''.join(part.capitalize() for part in name.split('_'))}-v0"


def register(task: Task) -> Task:
    """Add `task` under its name, and its Gymnasium twin (C MuJoCo) under gym_id(name).

    Raises:
        ValueError: the name, or one of its suites' names, is taken.
    """
    if task.name in _TASKS:
        raise ValueError(f"task {task.name!r} is registered already")
    taken = [s.name for s in task.suites if s.name in suites()]
    if taken:
        raise ValueError(
            f"task {task.name!r}: suite {taken[0]!r} is given by task {suites()[taken[0]][0].name!r}"
        )
    _TASKS[task.name] = task
    gymnasium.register(
        id=gym_id(task.name),
        entry_point="twowheel.envs.gym_env:TwoWheelGymEnv",
        kwargs={"config": task.name},
        max_episode_steps=round(task.config.episode_s / task.config.ctrl_dt),
    )
    return task


def get(name: str) -> Task:
    """The registered task `name`; KeyError naming the known ones for any other."""
    if name not in _TASKS:
        raise KeyError(f"unknown task {name!r}; known: {', '.join(_TASKS)}")
    return _TASKS[name]


def names() -> tuple[str, ...]:
    """Every registered task's name, in registration order."""
    return tuple(_TASKS)


def suites() -> dict[str, tuple[Task, Suite]]:
    """Every registered task's suites: name -> (the task that gives it, the suite), in registration order."""
    return {s.name: (task, s) for task in _TASKS.values() for s in task.suites}


for _module in PACKAGED:
    register(_module.TASK)
