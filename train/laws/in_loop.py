"""A classical law in the policy's loop: the Kalman filter and the LQR of the Lagrange model run with the env.

Three config keys use it (registry.BraxPPO and registry.SB3PPO):
- `in_loop_law`: which law, `lqr-planar` (estimator.FilteredLQR: the planar filter and LQR on the
  wheels, the legs held at the command) or `lqr` (full_lqr.FullLQR: the same wheels, and the full
  model's LQR on the legs, which holds roll and height). Both filter states start with the planar
  filter's, so the estimate below is the same for both.
- `estimate_obs`: the policy sees the env's observation and, after it, the filter's estimate z
  of the robot's states (order dynamics.STATE: position error, pitch, heading error, forward
  speed, pitch rate, yaw rate; the first entries of kalman.ESTIMATE, not its gyro biases and
  loads), scaled as the env scales those readings (ESTIMATE_SCALE), so every input is O(1).
- `residual_scale` s > 0: the env is driven by clip(lqr + s * action, -1, 1), lqr the action of
  the law on the same observation. A policy whose output is 0 is the law itself.

Both backends train with it: brax PPO inside the MJX step (agents/brax_in_loop.py), SB3 over the
C MuJoCo batch (agents/vec_env.py); agents/stack.py puts it in the policy stack of each. The law
is written once over an array namespace, as the task and the filter are: jax in the MJX step, numpy
over a C MuJoCo batch (those two and the run's controller, `Looped`), torch in the export
(lqr_torch.InLoopModule).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...envs import robot
from ...envs.config import EnvConfig
from .by_name import LAWS, law_name
from .estimator import FilteredLQR
from .full_lqr import FullLQR

# z in the env's observation units: position error x2, angles and speed as they are, rates x0.25
# (envs.task's scales for pos_error and gyro).
ESTIMATE_SCALE = np.array([2.0, 1.0, 1.0, 1.0, 0.25, 0.25])
ESTIMATE_SIZE = len(ESTIMATE_SCALE)  # kalman.PHYSICAL: what trained networks read


@dataclasses.dataclass(frozen=True)
class InLoop:
    """The filter, the LQR and how the policy's output combines with them."""

    law: FilteredLQR | FullLQR
    estimate_obs: bool
    residual_scale: float  # 0: the policy's output drives the env alone

    @classmethod
    def build(cls, env_cfg: EnvConfig, hp: Any) -> InLoop | None:
        """For a run's env config and training hyperparameters (registry.BraxPPO, registry.SB3PPO); None
        where neither key is set."""
        estimate, scale = bool(hp.estimate_obs), float(hp.residual_scale)
        if not (estimate or scale):
            return None
        law = LAWS[hp.in_loop_law]  # one of registry.IN_LOOP_LAWS, the filtered laws
        return cls(law.build(robot.load_model(), env_cfg.ctrl_dt, env_cfg), estimate, scale)

    @property
    def name(self) -> str:
        """The law's controller name (`lqr-planar` or `lqr`)."""
        return law_name(self.law)

    @property
    def state_size(self) -> int:
        """Entries of the law's filter state."""
        return self.law.state_size

    @property
    def extra_obs(self) -> int:
        """Inputs added to the env's observation."""
        return ESTIMATE_SIZE if self.estimate_obs else 0

    def initial_state(self, xp, batch_shape: tuple[int, ...]):
        """The filter state before an episode's first observation."""
        return self.law.initial_state(xp, batch_shape)

    def observe(self, xp, obs, state) -> tuple[Any, Any, Any]:
        """(lqr action [..., 4], next filter state [..., state_size], policy obs) for one observation."""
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

    def describe(self) -> dict[str, Any]:
        """What a policy file's meta['in_loop'] says of it (runs.policy_file.check_meta reads it)."""
        return {
            "law": self.name,
            "estimate_obs": self.estimate_obs,
            "residual_scale": self.residual_scale,
            "filter_state": self.state_size,
            "estimate_size": self.extra_obs,
        }


class Looped:
    """InLoop over a numpy batch, its filter state kept per episode: `observe` each observation,
    `command` each action. `reset()`, or a batch of another size, starts every episode afresh."""

    def __init__(self, loop: InLoop) -> None:
        self.loop = loop
        self.state: np.ndarray | None = None  # [B, loop.state_size]
        self.lqr: np.ndarray | None = None  # [B, 4]: lqr's action on the last observation

    def reset(self) -> None:
        self.state = None

    def observe(self, obs: np.ndarray, fresh: np.ndarray | None = None) -> np.ndarray:
        """The policy's observation [B, OBS + extra] (float32) of obs [B, OBS]; `fresh` [B] marks
        episodes that start with this observation."""
        obs = np.asarray(obs, np.float64)
        if self.state is None or self.state.shape[0] != obs.shape[0]:
            self.state = self.loop.initial_state(np, (obs.shape[0],))
        elif fresh is not None and fresh.any():
            self.state = np.where(fresh[:, None], self.loop.initial_state(np, (obs.shape[0],)), self.state)
        self.lqr, self.state, seen = self.loop.observe(np, obs, self.state)
        return seen.astype(np.float32)

    def peek(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The policy's observations [k, OBS + extra] of obs [k, OBS] that continue episodes `rows`
        [k], the state left as it is (an episode's last observation, for the value of its cut)."""
        _, _, seen = self.loop.observe(np, np.asarray(obs, np.float64), self.state[rows])
        return seen.astype(np.float32)

    def command(self, action: np.ndarray) -> np.ndarray:
        """What drives the env for the policy's `action` on the last observation."""
        return self.loop.command(np, self.lqr, np.asarray(action))
