"""InLoop (laws/in_loop.py) inside the MJX step: the brax env wrapper that brax PPO trains on."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

from ...envs.mjx_env import restart_episode
from ..laws.in_loop import InLoop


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
