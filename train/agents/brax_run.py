"""A brax_ppo run, as train/config/registry.py names it: the config's MJX env wrapped as the policy trains
on it, brax_ppo.train with its checkpoints in the run directory, and the check of a resume."""

from __future__ import annotations

import pickle
from typing import TYPE_CHECKING, Any

import jax

from ... import envs
from ...envs.wrappers import wrap_for_training
from ..laws.in_loop import ESTIMATE_SIZE
from ..runs import stop
from . import brax_ppo
from .stack import PolicyStack

if TYPE_CHECKING:
    from ..config import Config
    from ..runs.run_dir import RunDir


def make_env(cfg: Config) -> Any:
    """The MJX env of a run's config, wrapped as its policy trains on it (its PolicyStack)."""
    return PolicyStack.build(cfg.env, cfg.train).wrap_mjx(envs.make(cfg.env))


def train_run(
    cfg: Config, run: RunDir, meta: dict, restore: dict | None, progress: brax_ppo.ProgressCb
) -> brax_ppo.TrainResult:
    """Train `cfg` into `run`, continuing from `restore` ({step, payload}); each checkpoint is the
    pickled numpy params with `meta`, the last one at the result's step. Raises stop.Diverged
    (non-finite params, not saved) and stop.Interrupted (a stop was requested)."""

    def save(step: int, params: brax_ppo.Params) -> None:
        stop.check_finite(jax.tree.leaves(params), step)
        run.save_checkpoint(step, pickle.dumps(params), meta)
        if stop.requested():  # brax's loop cannot be left mid-epoch: stop at its next eval
            raise stop.Interrupted

    result = brax_ppo.train(
        make_env(cfg),
        cfg.train,
        seed=cfg.seed,
        episode_length=cfg.train.episode_length,
        checkpoint_cb=save,
        progress_cb=progress,
        wrap_env_fn=wrap_for_training,
        restore={"step": restore["step"], "params": pickle.loads(restore["payload"])} if restore else None,
    )
    if not run.checkpoints() or run.latest_checkpoint().step < result.step:
        save(result.step, result.params)
    return result


def config_mismatch(payload: bytes, hp: Any, frame: int) -> tuple[str, Any, Any] | None:
    """brax_ppo.config_mismatch on a checkpoint's bytes; `frame`: one observation frame's width."""
    return brax_ppo.config_mismatch(pickle.loads(payload), hp, frame, ESTIMATE_SIZE)
