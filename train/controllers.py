"""A CONTROLLER on the command line (run directory, exported policy.pt, `lqr`, `lqr-raw`) -> act, reset.

Every controller becomes `act(obs [B, OBS_SIZE]) -> action [B, 4]` in [-1, 1], the interface the
envs take, so eval and export have no special cases, and `reset(B)`, which the rollouts call at
each episode start: the full LQR's estimator keeps its state in the controller; the others ignore it.
"""

from __future__ import annotations

import dataclasses
import functools
import pickle
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from twowheel.envs import robot, task


class ControllerError(Exception):
    """A controller argument that names nothing loadable (one line)."""


def _stateless(batch_size: int) -> None:
    """The reset of a controller without memory between steps."""


@dataclasses.dataclass
class Controller:
    name: str
    kind: str  # lqr | brax_ppo | sb3_ppo | exported
    act: Callable[[np.ndarray], np.ndarray]
    source: object  # what export needs: FilteredLQR or LQRPolicy, numpy params, SB3 model, or None
    run: object = None  # the RunDir, for run directories
    step: int | None = None  # the env step of the checkpoint a run's policy was loaded from
    reset: Callable[[int], None] = _stateless  # called with the batch size at each episode start


CLASSICAL = ("lqr", "lqr-raw")  # estimator + LQR + held legs; the same LQR on the raw measurements


def load(arg: str) -> Controller:
    """Load `arg`: a classical controller's word (CLASSICAL), a run directory, or an exported .pt file."""
    if arg == "lqr":
        from twowheel.train.estimator import FilteredLQR, StatefulController

        full = StatefulController(FilteredLQR.build(robot.load_model(), robot.CONTROL_DT))
        return Controller("lqr", "lqr", full.act, full.policy, reset=full.reset)
    if arg == "lqr-raw":
        from twowheel.train.lqr import LQRPolicy

        pol = LQRPolicy.build(robot.load_model(), robot.CONTROL_DT)
        return Controller("lqr-raw", "lqr", lambda obs: pol.act(np, np.asarray(obs, np.float64)), pol)
    path = Path(arg)
    if path.is_dir():
        return _load_run(path)
    if path.is_file():
        return _load_exported(path)
    raise ControllerError(f"{arg}: not 'lqr', 'lqr-raw', a run directory or an exported policy file")


def _load_run(path: Path) -> Controller:
    from twowheel.train.launch import checkpoint_meta
    from twowheel.train.runs import RunDir, RunDirError, describe_skipped

    try:
        run = RunDir.open(path)
        cfg = run.config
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
        _, payload = run.load_checkpoint(ckpt, expected=checkpoint_meta(cfg))
    except RunDirError as e:
        raise ControllerError(str(e)) from None
    if cfg.algo == "brax_ppo":
        import jax.numpy as jnp

        from twowheel.train import brax_ppo

        params = pickle.loads(payload)
        fn = brax_ppo.make_inference_fn(task.OBS_SIZE, len(task.ACTIONS), cfg.train, params)
        return Controller(
            path.name,
            "brax_ppo",
            lambda obs: np.asarray(fn(jnp.asarray(obs, jnp.float32))),
            params,
            run,
            step=ckpt.step,
        )
    from twowheel.train import sb3_ppo

    model = sb3_ppo.load_policy(payload)
    act = functools.partial(sb3_ppo.deterministic_action, model)
    return Controller(path.name, "sb3_ppo", act, model, run, step=ckpt.step)


def _load_exported(path: Path) -> Controller:
    import torch

    from twowheel.train.export import ExportError, commands_to_actions, load_exported

    try:
        module, meta = load_exported(path)
    except ExportError as e:  # its message names the file already
        raise ControllerError(str(e)) from None

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            commands = module(torch.as_tensor(np.asarray(obs, np.float32))).numpy()
        return commands_to_actions(meta, commands)

    return Controller(
        path.stem if path.stem != "policy" else path.parent.name + "/policy.pt",
        "exported",
        act,
        None,
        reset=(lambda batch_size: module.reset()) if hasattr(module, "reset") else _stateless,
    )


def export(ctrl: Controller, out: Path) -> dict:
    """Write `ctrl` as a torch-only policy file at `out`; returns its metadata."""
    from twowheel.train.export import export_controller

    if ctrl.kind == "exported":
        raise ControllerError(f"{ctrl.name}: already an exported policy")
    model = robot.load_model()
    if ctrl.run is not None:
        cfg = ctrl.run.config
        spec = task.TaskSpec.build(cfg.env, model)
        return export_controller(
            ctrl.kind,
            ctrl.source,
            out,
            ctrl_dt=cfg.env["ctrl_dt"],
            spec=spec,
            hp=cfg.train,
            checkpoint_step=ctrl.step,
        )
    from twowheel import envs

    spec = task.TaskSpec.build(envs.default_config("balance"), model)
    return export_controller("lqr", ctrl.source, out, ctrl_dt=robot.CONTROL_DT, spec=spec)
