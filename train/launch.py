"""Layer 4: `twowheel train`: config -> run directory -> trained policy, read top to bottom.

1. the config was validated (train/config/) and the run directory made (train/runs/run_dir.py) by the CLI;
2. the algorithm's trainer (train/config/registry.py: Brax PPO on MJX, or SB3 PPO on C MuJoCo) trains,
   handing us checkpoints and progress, which land in ckpt/, metrics.jsonl and the progress line;
3. at the end: the training curve, and of the policy it returns, the exported torch policy and
   the eval report against LQR.
"""

from __future__ import annotations

import contextlib
import sys
import time
from typing import Any

from . import controllers
from .agents.stack import frame_size
from .config import Config, registry
from .config.validate import show
from .controllers.export import export
from .eval.evaluate import MUJOCO_LOG, evaluate
from .eval.rollout import mujoco_warnings
from .runs import atomic, stop
from .runs.metrics import plot_curves
from .runs.run_dir import RunDir, RunDirError, checkpoint_meta, describe_skipped

TRAINS_ON = {"mjx": "MJX, compiling first", "mujoco": "C MuJoCo"}  # registry.Algo.sim, in the first line


def _format_s(s: float | None) -> str:
    if s is None:
        return "?"
    m, s = divmod(int(s), 60)
    return f"{m}m{s:02d}s" if m else f"{s}s"


class Progress:
    """One line per report: env steps, steps/s, reward, ETA; compile time apart from training.

    Each metrics.jsonl row also gets `wall_s`, seconds since the launch (compiles included): the
    clock of the time-to-LQR-parity benchmark (scripts/bench_parity.py).
    """

    def __init__(self, total: int, metrics, tensorboard, t0: float):
        self.total, self.metrics, self.tensorboard, self.t0 = total, metrics, tensorboard, t0

    def __call__(self, p: dict) -> None:
        reward = p.get("eval/episode_reward")
        if p.get("heartbeat"):  # between reports: a line for the person watching, no metrics row
            self._print(p, reward)
            return
        row = {
            "env_steps": p["step"],
            "wall_s": round(time.time() - self.t0, 2),
            "steps_per_s": p.get("steps_per_s"),
            "reward": reward,
            "compile_s": p.get("compile_s"),
            "train_jit_s": p.get("train_jit_s"),  # of compile_s, inside training epochs
            "step_compile_s": p.get("step_compile_s"),  # of train_jit_s, XLA's compile of the step
            "train_s": p.get("train_s"),
            "episode_length": p.get("eval/episode_length"),
            "nonfinite": p.get("eval/episode_nonfinite"),  # fraction of episodes whose physics blew up
        }
        prefix = "eval/episode_reward/"
        row.update({f"reward/{k[len(prefix) :]}": v for k, v in p.items() if k.startswith(prefix)})
        row = {k: v for k, v in row.items() if v is not None}
        self.metrics.log(p["step"], row)
        for key, value in row.items():
            self.tensorboard.add_scalar(key, value, p["step"])
        self.tensorboard.flush()
        self._print(p, reward)

    def _print(self, p: dict, reward: float | None) -> None:
        total = p.get("total_steps") or self.total  # brax runs whole epochs: its real total
        shown = float("nan") if reward is None else reward
        print(
            f"[train] {p['step']:>11,d}/{total:,d} ({100 * p['step'] / total:3.0f}%) | "
            f"{(p.get('steps_per_s') or 0):>9,.0f} steps/s | reward {shown:8.2f} | "
            f"ETA {_format_s(p.get('eta_s'))} | compile {p.get('compile_s', 0):.0f}s",
            flush=True,
        )


def restore_point(cfg: Config, run: RunDir) -> dict | None:
    """{step, payload} of the checkpoint a resumed run continues from (None: a new run).

    RunDirError (one line) if it was trained on another robot model or observation layout."""
    if run.resume_from is None:
        return None
    ck_meta, payload = run.load_checkpoint(run.resume_from, expected=checkpoint_meta(cfg))
    if (found := _config_mismatch(cfg, payload)) is not None:  # config.yaml edited since: refused
        key, have, want = found
        raise RunDirError(
            f"{run.path}: --resume needs the run's own config, but {key} is {show(want)} in "
            f"{run.config_path} and {show(have)} in its checkpoint at step {ck_meta['step']:,d}, whose "
            "parameters do not fit it; set it back, or train that change in a new --run-dir"
        )
    return {"step": ck_meta["step"], "payload": payload}


def _config_mismatch(cfg: Config, payload: bytes) -> tuple[str, Any, Any] | None:
    """(key, the checkpoint's value, the config's) where the networks of `cfg` cannot take the
    checkpoint's parameters, or None; read off the payload, nothing built or compiled."""
    check = registry.resolve(registry.algo(cfg.algo).resume_check)  # its backend's libraries load now
    return check(payload, cfg.train, frame_size(cfg.train))


def train(cfg: Config, run: RunDir, restore: dict | None = None) -> int:
    """Train `cfg` into `run`, continuing from `restore` (see restore_point); exit status 0 or 1.

    1 = the parameters diverged (NaN/Inf): the bad ones are not saved, the last good checkpoint stays.
    """
    t0 = time.time()
    meta = checkpoint_meta(cfg)
    algo = registry.algo(cfg.algo)
    if run.skipped:
        print(
            f"[train] warning: skipped damaged checkpoints: {describe_skipped(run.skipped)}", file=sys.stderr
        )
    if restore is not None:
        print(f"[train] resuming {run.path} from step {restore['step']:,d}", flush=True)
    # the first progress line follows the compile (a minute on 2 CPU cores): say what is coming
    where = TRAINS_ON[algo.sim]
    print(
        f"[train] {cfg.task} with {cfg.algo}, {cfg.timesteps:,d} env steps on {where} -> {run.path}",
        flush=True,
    )
    from tensorboardX import SummaryWriter  # lazy: tensorboardX loads once training starts

    metrics = run.metrics()
    if metrics.dropped:
        print(f"[train] warning: {run.metrics_path}: {metrics.dropped}", file=sys.stderr)
    tensorboard = SummaryWriter(str(run.path / "tensorboard"))
    progress = Progress(cfg.timesteps, metrics, tensorboard, t0)
    try:
        with stop.handling(), mujoco_warnings(run.path / MUJOCO_LOG):  # SB3's C MuJoCo envs warn there
            trainer = registry.resolve(algo.trainer)  # its libraries (jax, brax; torch, SB3) load now
            result = trainer(cfg, run, meta, restore, progress)
    except stop.Interrupted:
        result = None
    except stop.Diverged as e:
        last = run.latest_checkpoint()
        kept = f"the last good checkpoint is {last.path}" if last else "no checkpoint was written"
        print(f"[train] stopped: {e}; {kept}. Lower train.learning_rate and start a new run.", flush=True)
        return 1
    except atomic.DiskFull as e:  # the CLI's one line, exit 2: what was written, how to go on
        last = run.latest_checkpoint()
        then = f"twowheel train {run.config_path} --run-dir {run.path} --resume"
        kept = (
            f"the last complete checkpoint is step {last.step:,d}; free space, then: {then}"
            if last
            else "no checkpoint was written; free space, then train again with a new --run-dir"
        )
        raise atomic.DiskFull(f"{e}; {kept}") from None
    finally:
        metrics.close()
        _close_tensorboard(tensorboard)
        with contextlib.suppress(atomic.DiskFull):  # the curve redraws from metrics.jsonl on the next run
            plot_curves(run.path)
    if result is None or stop.requested():
        last = run.latest_checkpoint()
        if last is None:
            print("[train] stopped before the first checkpoint: nothing to resume", flush=True)
            return 0
        print(
            f"[train] stopped at step {last.step:,d}; continue with: twowheel train {run.config_path} "
            f"--run-dir {run.path} --resume",
            flush=True,
        )
        return 0
    finish(run, result)
    print(
        f"[train] done: {result.step:,d} env steps in {_format_s(time.time() - t0)} "
        f"(compile {result.compile_s:.0f}s, training {result.train_s:.0f}s) -> {run.path}",
        flush=True,
    )
    return 0


def _close_tensorboard(tensorboard) -> None:
    """Close the TensorBoard writer. On a full disk its last events are lost (metrics.jsonl holds every
    one) and its event writers are stopped as closed (tensorboardX 2.6's private state), so its exit
    hook does not flush again and print a traceback."""
    try:
        tensorboard.close()
    except OSError as e:
        if e.errno not in atomic.FULL:
            raise
        for writer in (tensorboard.all_writers or {}).values():
            events = writer.event_writer
            with contextlib.suppress(Exception):
                events._worker.stop()
            events._closed = True


def finish(run: RunDir, result: Any) -> None:
    """The end of a run: policy.pt2 (torch only) and the eval report against the LQR, of the policy
    `result` holds (the trainer's, in memory: the parameters its last checkpoint saved)."""
    policy = controllers.trained_policy(run.path.name, run.config, result)
    export(policy, run.policy_path)
    print(f"[train] exported {run.policy_path}", flush=True)
    cfg = run.config
    if run.eval_dir.exists():  # a resumed run re-evaluates: keep the old report beside the new
        run.eval_dir.rename(run.eval_dir.with_name(f"eval-before-{time.strftime('%Y%m%d-%H%M%S')}"))
    evaluate([policy, controllers.load("lqr")], cfg.eval.suite, cfg.eval.sim, cfg.eval.episodes, run.eval_dir)
