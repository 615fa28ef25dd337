"""Layer 2: a CONTROLLER on the command line (a word, a run directory, a policy.pt2) -> a Controller."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ..config import Config, registry
from ..runs.run_dir import Checkpoint, RunDir, RunDirError, checkpoint_meta, describe_skipped
from .base import Controller, ControllerError

__all__ = ["CLASSICAL", "Controller", "ControllerError", "checkpoint_policy", "load", "trained_policy"]

CLASSICAL = tuple(registry.LAWS)  # the classical controllers' names (registry.LAWS says what each is)


def load(arg: str) -> Controller:
    """The controller a CONTROLLER argument names.

    Args:
        arg: "lqr" (Kalman filter + gain-scheduled LQR on the wheels, the full model's LQR on the
            legs), "lqr-planar" (the same with held legs) or "lqr-raw" (its LQR on the raw
            measurements); a run directory (its newest complete checkpoint); or an exported
            policy file (policy.pt2, or an older .pt).

    Returns:
        A Controller: `reset(batch)`, `act(obs [B, OBS_SIZE]) -> actions [B, 4] in [-1, 1]`,
        `describe()`, `to_torch()`. Its libraries (scipy; jax; torch) load with it, not before.

    Raises:
        ControllerError: one line naming the argument and what is wrong with it.
    """
    if arg in CLASSICAL:
        # lazy, as below: each kind loads its own libraries (scipy; jax; torch), none the others'
        from .lqr import LQR

        return LQR.build(arg)
    path = Path(arg)
    if path.is_dir():
        return _load_run(path)
    if path.is_file():
        from .exported import ExportedPolicy

        return ExportedPolicy(path)
    words = ", ".join(f"'{w}'" for w in CLASSICAL)
    raise ControllerError(f"{arg}: not {words}, a run directory or an exported policy file")


def _load_run(path: Path) -> Controller:
    """The policy of a run directory's newest complete checkpoint."""
    try:
        run = RunDir.open(path)
        complete, skipped = run.scan()
        if not complete:
            why = f" (skipped {describe_skipped(skipped)})" if skipped else " yet"
            raise ControllerError(f"{path}: run directory holds no complete checkpoint{why}")
        ckpt = complete[-1]
        if newer := [s for s in skipped if s.step > ckpt.step]:
            print(
                f"warning: {path}: skipped damaged checkpoints {describe_skipped(newer)}; "
                f"using the one at step {ckpt.step:,d}",
                file=sys.stderr,
            )
        return checkpoint_policy(run, ckpt)
    except RunDirError as e:
        raise ControllerError(str(e)) from None


def checkpoint_policy(run: RunDir, ckpt: Checkpoint) -> Controller:
    """The deterministic policy of one complete checkpoint of `run` (not only its newest).

    Raises:
        RunDirError: the checkpoint does not match the run (robot model, observation layout).
        ControllerError: its parameters do not fit the run's config.
    """
    cfg = run.config
    _, payload = run.load_checkpoint(ckpt, expected=checkpoint_meta(cfg))
    return _policy_class(cfg).from_checkpoint(run.path.name, payload, cfg, ckpt.step)


def trained_policy(name: str, cfg: Config, result: Any) -> Controller:
    """The policy a trainer has just returned (registry.Algo.trainer's result), from the parameters it
    holds in memory: the ones its last checkpoint saved."""
    return _policy_class(cfg).from_result(name, result, cfg)


def _policy_class(cfg: Config) -> type:
    """The Controller class of `cfg`'s algorithm, imported now: each loads its own libraries (jax;
    torch and SB3), none the others'."""
    return registry.resolve(registry.algo(cfg.algo).controller)
