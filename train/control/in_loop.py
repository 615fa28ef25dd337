"""`lqr` in the policy's loop: the Kalman filter and the LQR of the Lagrange model run with the env.

Two config keys use it (config.BraxPPO):
- `estimate_obs`: the policy sees the env's observation and, after it, the filter's estimate z
  (order dynamics.STATE: position error, pitch, heading error, forward speed, pitch rate, yaw
  rate), scaled as the env scales those readings (ESTIMATE_SCALE), so every input is O(1).
- `residual_scale` s > 0: the env is driven by clip(lqr + s * action, -1, 1), `lqr` being
  estimator.FilteredLQR on the same observation. A policy whose output is 0 is `lqr` itself.

The law is written once over an array namespace, as the task and the filter are: numpy for a C
MuJoCo batch (the run's controller), jax inside the MJX step (LQRInLoop, vmapped by brax), torch
in the export (lqr_torch.InLoopModule).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State, Wrapper

from twowheel.envs import robot
from twowheel.envs.config import EnvConfig
from twowheel.envs.mjx_env import restart_episode
from twowheel.train.control.estimator import FilteredLQR

# z in the env's observation units: position error x2, angles and speed as they are, rates x0.25
# (envs.task's scales for pos_error and gyro).
ESTIMATE_SCALE = np.array([2.0, 1.0, 1.0, 1.0, 0.25, 0.25])
ESTIMATE_SIZE = len(ESTIMATE_SCALE)


@dataclasses.dataclass(frozen=True)
class InLoop:
    """The filter, the LQR and how the policy's output combines with them."""

    law: FilteredLQR
    estimate_obs: bool
    residual_scale: float  # 0: the policy's output drives the env alone

    @classmethod
    def build(cls, env_cfg: EnvConfig, hp: Any) -> InLoop | None:
        """For a run's env config and brax_ppo hyperparameters; None where neither key is set."""
        estimate, scale = bool(hp.estimate_obs), float(hp.residual_scale)
        if not (estimate or scale):
            return None
        return cls(FilteredLQR.build(robot.load_model(), env_cfg.ctrl_dt, env_cfg), estimate, scale)

    @property
    def extra_obs(self) -> int:
        """Inputs added to the env's observation."""
        return ESTIMATE_SIZE if self.estimate_obs else 0

    def initial_state(self, xp, batch_shape: tuple[int, ...]):
        """The filter state before an episode's first observation."""
        return self.law.initial_state(xp, batch_shape)

    def observe(self, xp, obs, state) -> tuple[Any, Any, Any]:
        """(lqr action [..., 4], next filter state [..., STATE_SIZE], policy obs) for one observation."""
        action, nxt = self.law.step(xp, obs, state)
        if not self.estimate_obs:
            return action, nxt, obs
        z = nxt[..., :ESTIMATE_SIZE] * xp.asarray(ESTIMATE_SCALE, dtype=obs.dtype)
        return action, nxt, xp.concatenate([obs, xp.asarray(z, dtype=obs.dtype)], axis=-1)

    def command(self, xp, lqr_action, action):
        """What drives the env: the policy's action, or clip(lqr + s * action) for a residual."""
        if not self.residual_scale:
            return action
        return xp.clip(lqr_action + self.residual_scale * action, -1.0, 1.0)


class LQRInLoop(Wrapper):
    """A brax env (one env, before batching) with InLoop around it.

    The filter state and `lqr`'s action for the current observation travel in
    state.info['in_loop']; an episode's first ones are kept in info['first_in_loop'] and taken back
    on its first step, so brax's own AutoResetWrapper restarts them too (mjx_env.restart_episode).
    """

    def __init__(self, env: Env, loop: InLoop):
        super().__init__(env)
        self.loop = loop
        self._obs_size = env.observation_size

    @property
    def observation_size(self) -> int:
        return self._obs_size + self.loop.extra_obs

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state = self._observed(state, self.loop.initial_state(jnp, ()))
        return state.replace(info={**state.info, "first_in_loop": {"in_loop": state.info["in_loop"]}})

    def step(self, state: State, action: jax.Array) -> State:
        info = restart_episode(state.info, "first_in_loop")
        drive = self.loop.command(jnp, info["in_loop"]["action"], action)
        inner = state.replace(obs=state.obs[..., : self._obs_size], info=info)
        state = self.env.step(inner, drive)
        return self._observed(state, state.info["in_loop"]["state"])

    def _observed(self, state: State, filter_state: jax.Array) -> State:
        action, nxt, obs = self.loop.observe(jnp, state.obs, filter_state)
        info = {**state.info, "in_loop": {"action": action, "state": nxt}}
        return state.replace(obs=obs, info=info)
