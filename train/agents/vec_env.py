"""An SB3 VecEnv over one envs.cpu_batch.CpuBatch: every env of the batch stepped by one call.

SB3's semantics, as DummyVecEnv over `TimeLimit(TwoWheelGymEnv)` has them: finished envs reset
themselves (their last observation in info['terminal_observation']), episodes are cut at the
config's episode length (info['TimeLimit.truncated'] when the cut, not a fall, ended them), seeds
and options apply at the next reset(). InLoopVecEnv puts `lqr` in the loop (laws/in_loop.py).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvStepReturn,
    VecEnvWrapper,
)

from ...envs.config import EnvConfig
from ...envs.cpu_batch import PER_ENV, CpuBatch, spaces, split_info
from ..laws.in_loop import InLoop, Looped


class BatchVecEnv(VecEnv):
    """`n_envs` envs of one resolved env config."""

    actions: np.ndarray  # of the pending step (step_async)

    def __init__(self, env_cfg: EnvConfig, n_envs: int):
        self.cfg = env_cfg
        self.batch = CpuBatch(self.cfg, n_envs)
        self.max_steps = round(self.cfg.episode_s / self.cfg.ctrl_dt)
        self.render_mode = None  # what VecEnv.__init__ reads back through get_attr
        self._steps = np.zeros(n_envs, int)  # of each env's episode so far
        super().__init__(n_envs, *spaces())

    def reset(self) -> np.ndarray:
        """New episodes for every env, with the seeds and options set since the last reset."""
        for i, seed in enumerate(self._seeds):
            if seed is not None:
                self.batch.rngs[i] = np.random.default_rng(seed)  # what gymnasium's reset(seed=) makes
        obs = self.batch.reset(range(self.num_envs), self._options)
        self._steps[:] = 0
        self.reset_infos = [{"command": c} for c in self.batch.command.copy()]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """(obs, reward, done, infos) of every env; a finished env's obs is its next episode's first."""
        obs, reward, terminated, info = self.batch.step(self.actions)
        self._steps += 1
        out_of_time = self._steps >= self.max_steps
        dones = terminated | out_of_time
        infos = split_info(info)
        for info_i, truncated in zip(infos, (out_of_time & ~terminated).tolist()):
            info_i["TimeLimit.truncated"] = truncated
        if dones.any():
            idx = np.flatnonzero(dones)
            for i in idx:
                infos[i]["terminal_observation"] = obs[i].copy()
            obs[idx] = self.batch.reset(idx)
            self._steps[idx] = 0
            for i in idx:
                self.reset_infos[i] = {"command": self.batch.command[i].copy()}
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        """Nothing to release: the batch holds no renderer, thread or process."""

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Row i of the batch's per-env state (envs.cpu_batch.PER_ENV) or an attribute all envs share."""
        idx = self._get_indices(indices)
        if attr_name in PER_ENV:
            rows = getattr(self.batch, attr_name)
            return [rows[i] for i in idx]
        return [getattr(self, attr_name) for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Write row i of the batch's per-env state; shared attributes cannot differ per env."""
        if attr_name not in PER_ENV:
            raise NotImplementedError(f"{attr_name!r} is shared by the batch; per-env: {', '.join(PER_ENV)}")
        rows = getattr(self.batch, attr_name)
        for i in self._get_indices(indices):
            rows[i] = value

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs):
        """The envs are rows of one batch, with no methods of their own (SB3 calls this only for HER)."""
        raise NotImplementedError("BatchVecEnv envs have no per-env methods")

    def env_is_wrapped(self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None) -> list:
        """No env is wrapped: the time limit is the VecEnv's own."""
        return [False for _ in self._get_indices(indices)]


class InLoopVecEnv(VecEnvWrapper):
    """A VecEnv with InLoop around it: the policy sees the observation and `lqr`'s estimate (with
    `estimate_obs`), and its action drives the env as InLoop.command makes it (a residual on `lqr`).

    The filter restarts with each episode; a finished episode's info['terminal_observation'] is seen
    through the filter state that episode ended with.
    """

    def __init__(self, venv: VecEnv, loop: InLoop) -> None:
        space = venv.observation_space
        wide = loop.extra_obs
        observation_space = gymnasium.spaces.Box(
            np.concatenate([space.low, np.full(wide, -np.inf, np.float32)]),
            np.concatenate([space.high, np.full(wide, np.inf, np.float32)]),
            dtype=np.float32,
        )
        super().__init__(venv, observation_space=observation_space)
        self.looped = Looped(loop)

    def reset(self) -> np.ndarray:
        self.looped.reset()
        return self.looped.observe(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(self.looped.command(actions))

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        if ended.size:
            last = self.looped.peek(np.stack([infos[i]["terminal_observation"] for i in ended]), ended)
            for i, seen in zip(ended, last):
                infos[i]["terminal_observation"] = seen
        return self.looped.observe(obs, fresh=dones), reward, dones, infos
