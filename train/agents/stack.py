"""The policy stack: what a trained policy sees and what its action drives, read once from a run's config.

From the env's observation out: the in-loop law (laws/in_loop.py, `in_loop_law`) appends its
Kalman estimate (`estimate_obs`) and takes the policy's action as a residual on its own
(`residual_scale`); the policy reads the last `obs_history` of those frames, oldest first; a
privileged critic (`privileged_critic`) learns values from the true state beside them.

PolicyStack says which of these a run has and assembles them for each consumer:
- `wrap_mjx`: the MJX env brax PPO trains on (brax_in_loop.LQRInLoop, envs.wrappers.ObsHistory,
  envs.wrappers.PrivilegedObs);
- `wrap_vec_env`: the C MuJoCo VecEnv SB3 PPO trains on (vec_env.InLoopVecEnv);
- `runner`: a controller's act and reset over numpy batches (StackRunner);
- `to_torch`: the exported module around the network (lqr_torch.InLoopModule, mlp_torch.HistoryMLP);
- `describe`: what a controller's description and its policy file say of it.
A new stack option is a field here and a branch in each of those.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from ...envs.config import EnvConfig
from ...envs.task import OBS_SIZE

if TYPE_CHECKING:
    from brax.envs.base import Env
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
    from torch import nn

    from ..laws.in_loop import InLoop


def frame_size(hp: Any) -> int:
    """One observation frame's width for training hyperparameters `hp`: the env's, and the estimate's."""
    if not hp.estimate_obs:
        return OBS_SIZE
    from ..laws.in_loop import ESTIMATE_SIZE  # lazy: the laws (scipy) load for estimate_obs only

    return OBS_SIZE + ESTIMATE_SIZE


@dataclasses.dataclass(frozen=True)
class PolicyStack:
    """The in-loop law, the observation history and the privileged critic of one run."""

    loop: InLoop | None  # None: the policy's action drives the env, it sees the env's observation
    frames: int  # observation frames the policy reads, the current one included
    frame_size: int  # each frame's width (frame_size above)
    privileged: bool  # the critic sees envs.transition.privileged (brax PPO's value_obs_key)

    @classmethod
    def build(cls, env_cfg: EnvConfig, hp: Any) -> PolicyStack:
        """For a run's env config and training hyperparameters (registry.BraxPPO, registry.SB3PPO)."""
        from ..laws.in_loop import InLoop  # lazy: a budget check reads frame_size alone

        # SB3PPO has no obs_history or privileged_critic: one frame, a critic on the policy's input
        frames, privileged = int(getattr(hp, "obs_history", 1)), bool(getattr(hp, "privileged_critic", False))
        return cls(InLoop.build(env_cfg, hp), frames, frame_size(hp), privileged)

    @property
    def input_size(self) -> int:
        """The policy network's input width."""
        return self.frames * self.frame_size

    @property
    def state_size(self) -> int:
        """The exported module's state: the filter's (InLoopModule), then the history's (HistoryMLP)."""
        history = 1 + (self.frames - 1) * self.frame_size if self.frames > 1 else 0
        return (self.loop.state_size if self.loop is not None else 0) + history

    def describe(self) -> dict[str, Any]:
        """The keys a controller's description adds for its stack (runs.policy_file.check_meta reads them)."""
        out: dict[str, Any] = {"state_size": self.state_size}
        if self.loop is not None:
            out["in_loop"] = self.loop.describe()
        return out if self.frames == 1 else {**out, "obs_history": self.frames}

    def wrap_mjx(self, env: Env) -> Env:
        """A one-env MJX env (envs.make) as the policy trains on it."""
        from ...envs.wrappers import ObsHistory, PrivilegedObs
        from .brax_in_loop import LQRInLoop

        if self.loop is not None:  # inside the history: each frame holds its estimate
            env = LQRInLoop(env, self.loop)
        if self.frames > 1:  # the policy's frames; the critic's privileged obs is not stacked
            env = ObsHistory(env, self.frames)
        if self.privileged:
            env = PrivilegedObs(env)
        return env

    def wrap_vec_env(self, venv: VecEnv) -> VecEnv:
        """A C MuJoCo VecEnv (vec_env.BatchVecEnv) as the policy trains on it."""
        from .vec_env import InLoopVecEnv

        if self.frames > 1 or self.privileged:
            raise NotImplementedError("the C MuJoCo VecEnv has no observation history or privileged critic")
        return venv if self.loop is None else InLoopVecEnv(venv, self.loop)

    def runner(self) -> StackRunner:
        """The stack over numpy batches, for a controller's act and reset."""
        return StackRunner(self)

    def to_torch(self, network: nn.Module) -> nn.Module:
        """The exported module: `network` (policy input -> action) inside the stack."""
        from ..laws.lqr_torch import InLoopModule
        from ..laws.mlp_torch import HistoryMLP

        policy = network if self.frames == 1 else HistoryMLP(network, self.frames, self.frame_size)
        return policy if self.loop is None else InLoopModule(self.loop, policy)


class StackRunner:
    """A PolicyStack over a numpy batch, kept per episode: `observe` each observation into the
    policy's input, `command` each of its actions. The frames live here as envs.wrappers.ObsHistory
    keeps them in training: `reset()`, or a batch of another size, fills every frame with the next
    observation and restarts the filter."""

    def __init__(self, stack: PolicyStack) -> None:
        from ..laws.in_loop import Looped  # lazy, as PolicyStack.build's

        self.frames = stack.frames
        self.looped = Looped(stack.loop) if stack.loop is not None else None
        self.history: np.ndarray | None = None  # [B, frames, frame_size], oldest first

    def reset(self) -> None:
        self.history = None
        if self.looped is not None:
            self.looped.reset()

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """The policy's input [B, input_size] (float32) for the env's observation [B, OBS_SIZE]."""
        obs = np.asarray(obs, np.float32)
        if self.looped is not None:
            obs = self.looped.observe(obs)
        if self.frames == 1:
            return obs
        if self.history is None or self.history.shape[0] != obs.shape[0]:
            self.history = np.repeat(obs[:, None], self.frames, axis=1)
        else:
            self.history = np.concatenate([self.history[:, 1:], obs[:, None]], axis=1)
        return self.history.reshape(obs.shape[0], -1)

    def command(self, action: np.ndarray) -> np.ndarray:
        """What drives the env for the policy's `action` on the last observation."""
        return action if self.looped is None else self.looped.command(action)
