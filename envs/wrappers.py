"""Training wrappers: brax's Vmap and Episode wrappers plus a reset that redraws the episode.

brax's own AutoResetWrapper puts a finished env back to its very first state, so every env
would replay one start, one command and one randomized model for the whole run. Our reset is
cheap (no mjx.forward: the next mjx.step recomputes everything from qpos and qvel), so finished
envs get a genuinely new episode instead.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper
from brax.envs.wrappers.training import EpisodeWrapper, VmapWrapper

from . import transition
from .mjx_env import restart_episode


class RedrawResetWrapper(Wrapper):
    """Replaces finished envs (done) with a fresh reset drawn from their own rng."""

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:  # brax's EpisodeWrapper counts from the previous done
            state.info.update(steps=jnp.where(state.done, 0, state.info["steps"]))
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        fresh = self.env.reset(jax.vmap(lambda k: jax.random.fold_in(k, 1))(state.info["rng"]))

        def pick(new, old):
            done = jnp.reshape(state.done, state.done.shape + (1,) * (old.ndim - state.done.ndim))
            return jnp.where(done > 0, new, old)

        info = jax.tree.map(pick, fresh.info, state.info)
        # PPO bootstraps from the stepped transition: keep its truncation flag and step count; the
        # finished episode's sums stay readable (training-rollout metrics) until EpisodeWrapper's
        # next step clears them on `episode_done`.
        for key in ("truncation", "steps", "episode_metrics", "episode_done"):
            info[key] = state.info[key]
        return state.replace(
            pipeline_state=jax.tree.map(pick, fresh.pipeline_state, state.pipeline_state),
            obs=jax.tree.map(pick, fresh.obs, state.obs),
            info=info,
        )


class PrivilegedObs(Wrapper):
    """Observations as {'state': the policy's, 'privileged_state': transition.privileged} (one env).

    For an asymmetric actor-critic (brax PPO's `value_obs_key`): the critic learns values from the
    true state and the episode's hidden draws, the policy still acts on the noisy sensors alone.
    """

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        return {"state": (self.env.observation_size,), "privileged_state": (transition.PRIVILEGED_SIZE,)}

    def reset(self, rng: jax.Array) -> State:
        return self._with_privileged(self.env.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        return self._with_privileged(self.env.step(state.replace(obs=state.obs["state"]), action))

    def _with_privileged(self, state: State) -> State:
        info, data = state.info, state.pipeline_state
        carry = transition.Carry(**{k: info[k] for k in transition.Carry._fields})
        spec = self.env.spec
        extra = transition.privileged(
            jnp, spec, carry, data.qpos, data.qvel, info["down"], info["model_u"], info["latency"]
        )
        return state.replace(obs={"state": state.obs, "privileged_state": extra})


class ObsHistory(Wrapper):
    """The policy's observation as the last `frames` observations, oldest first, flat (one env).

    The env keeps its own observation (OBS_SIZE: the LQR and the reports read it by field); the
    frames live in state.info['obs_history'] [frames, OBS_SIZE], so they survive outer wrappers that
    reshape `obs` (PrivilegedObs over this one: the critic's privileged obs is not stacked). Reset
    fills every frame with the first observation, as the controllers and the exported policy do on
    C MuJoCo (no zeros a real robot never sends). The observation holds the last action, so the
    frames are an observation-and-action history. A finished episode's frames go with its info
    under wrap_for_training's reset; under brax's AutoResetWrapper, which keeps the info, the first
    frames come back on the episode's first step (mjx_env.restart_episode).
    """

    def __init__(self, env: Env, frames: int):
        super().__init__(env)
        if frames < 1:
            raise ValueError(f"frames must be >= 1, got {frames}")
        self.frames = int(frames)

    @property
    def observation_size(self) -> int:
        return self.frames * self.env.observation_size

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        history = jnp.repeat(state.obs[None], self.frames, axis=0)
        state = state.replace(info={**state.info, "first_obs_history": {"obs_history": history}})
        return self._stacked(state, history)

    def step(self, state: State, action: jax.Array) -> State:
        state = state.replace(info=restart_episode(state.info, "first_obs_history"))
        history = state.info["obs_history"]
        state = self.env.step(state.replace(obs=history[-1]), action)
        return self._stacked(state, jnp.concatenate([history[1:], state.obs[None]]))

    def _stacked(self, state: State, history: jax.Array) -> State:
        return state.replace(obs=history.reshape(-1), info={**state.info, "obs_history": history})


def wrap_for_training(
    env: Env, episode_length: int = 1000, action_repeat: int = 1, randomization_fn=None
) -> Wrapper:
    """brax's `wrap` with our reset; randomization is per episode inside the env (randomization_fn unused)."""
    if randomization_fn is not None:
        raise ValueError("twowheel envs randomize per episode themselves; pass no randomization_fn")
    return RedrawResetWrapper(EpisodeWrapper(VmapWrapper(env), episode_length, action_repeat))
