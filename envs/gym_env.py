"""The Gymnasium env on C MuJoCo: one env of envs/cpu_batch.py (the same task definitions as MJX)."""

from __future__ import annotations

import weakref

import gymnasium
import mujoco
import numpy as np

from .. import envs
from . import tasks
from .config import EnvConfig
from .cpu_batch import CpuBatch, spaces, split_info


def _row(name: str, cast: type | None = None) -> property:
    """Env 0's entry of the batch's per-env state `name`, read and written through the batch."""

    def get(self):
        value = getattr(self._batch, name)[0]
        return cast(value) if cast else value

    def put(self, value) -> None:
        getattr(self._batch, name)[0] = value

    return property(get, put, doc=f"this env's `{name}` (envs.cpu_batch.CpuBatch)")


class TwoWheelGymEnv(gymnasium.Env):
    """A task's Gymnasium twin (`TwoWheel-Balance-v0`, envs.tasks.gym_id) of a resolved env config, or of
    a task's name and overrides."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    command = _row("command")
    pos_ref = _row("pos_ref", float)
    yaw_ref = _row("yaw_ref", float)
    axle_xy = _row("axle_xy")
    travel_error = _row("travel_error", float)
    last_action = _row("last_action")
    ctrl_queue = _row("ctrl_queue")
    latency = _row("latency", int)
    down = _row("down")

    def __init__(self, config: EnvConfig | str = tasks.DEFAULT, render_mode: str | None = None, **overrides):
        self.cfg = envs.resolve_config(config, overrides)
        self._batch = CpuBatch(self.cfg, 1)
        self.task_spec = self._batch.spec
        self.metadata = {**self.metadata, "render_fps": round(1 / self.cfg.ctrl_dt)}
        self.render_mode = render_mode
        self._renderer = None
        self.observation_space, self.action_space = spaces()

    @property
    def model(self) -> mujoco.MjModel:
        """This env's own MjModel: randomization writes into it."""
        return self._batch.models[0]

    @property
    def data(self) -> mujoco.MjData:
        return self._batch.datas[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Random episode; `options` may fix `start`, `model` (uniform draws) and `command` (eval)."""
        super().reset(seed=seed)
        self._batch.rngs[0] = self.np_random
        obs = self._batch.reset([0], [options])
        return obs[0], {"command": self.command.copy()}

    def step(self, action):
        obs, reward, terminated, info = self._batch.step(np.asarray(action, dtype=np.float64)[None])
        return obs[0], float(reward[0]), bool(terminated[0]), False, split_info(info)[0]

    def render(self):
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
            # Closed with the env, or at the latest at interpreter exit while its GL context can
            # still be released: left to the renderer's __del__, that fails at exit with tracebacks.
            self._release = weakref.finalize(self, self._renderer.close)
        self._renderer.update_scene(self.data, camera="track")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._release()
            self._renderer = None
