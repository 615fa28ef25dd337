"""Time from launch to LQR parity: every checkpoint of a run against the LQR on the parity scenarios.

    python scripts/bench_parity.py RUN_DIR [--episodes N] [--sim mjx|mujoco]

Balance runs meet the tilt-recovery sweep (5-40 deg): parity = success rate >= the LQR's. Drive runs
meet the four tracking scenarios: parity = no more falls than the LQR and a tracking error (speed
RMSE [m/s] + yaw-rate RMSE [rad/s], mean over the scenarios) at or below the LQR's. The clock is
`wall_s` of the run's metrics.jsonl at the checkpoint's step (seconds since launch, compiles
included), so train with `keep_checkpoints` large enough to keep every eval's checkpoint.
Prints one table and the `ppo_<task>_seconds_to_lqr_parity` row for BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import pickle
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

from twowheel.envs import task
from twowheel.train import brax_ppo, controllers
from twowheel.train.evaluate import metrics
from twowheel.train.metrics import read_metrics
from twowheel.train.rollout import run_suite
from twowheel.train.runs import RunDir, checkpoint_meta
from twowheel.train.scenarios import suite


def parity_scenarios(task_name: str, episodes: int) -> list:
    """Balance: the tilt-recovery sweep; drive: the four tracking scenarios."""
    scenarios = suite(task_name, episodes)
    return scenarios[:1] if task_name == "balance" else [s for s in scenarios if s.kind == "tracking"]


def policy_act(run: RunDir, ck) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of one checkpoint of a brax_ppo run."""
    cfg = run.config
    _, payload = run.load_checkpoint(ck, expected=checkpoint_meta(cfg))
    fn = brax_ppo.make_inference_fn(task.OBS_SIZE, len(task.ACTIONS), cfg.train, pickle.loads(payload))
    return lambda obs: np.asarray(fn(jnp.asarray(obs, jnp.float32)))


def score(task_name: str, scenarios, act, sim: str) -> tuple[float, float, list[tuple[float, float]]]:
    """(success rate, tracking error or nan, [(speed, yaw-rate RMSE)] per scenario) of one controller."""
    return summarize(task_name, scenarios, run_suite(scenarios, act, sim, seed=0))


def summarize(task_name: str, scenarios, traces: dict) -> tuple[float, float, list[tuple[float, float]]]:
    """score's figures from run_suite's traces (which may hold more scenarios than these)."""
    rows = [metrics(sc, traces[sc.name]) for sc in scenarios]
    success = float(np.mean([r["success_rate"] for r in rows]))
    pairs = [(r.get("speed_rmse_m_s", np.nan), r.get("yaw_rate_rmse_rad_s", np.nan)) for r in rows]
    if task_name == "balance":
        return success, float("nan"), pairs
    err = [v + w if np.isfinite(v + w) else np.inf for v, w in pairs]  # a scenario lost to falls: inf
    return success, float(np.mean(err)), pairs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--sim", default="mjx", choices=("mjx", "mujoco"))
    args = ap.parse_args()
    run = RunDir.open(args.run)
    cfg = run.config
    if cfg.algo != "brax_ppo":
        raise SystemExit(f"{args.run}: parity is benchmarked for brax_ppo runs, not {cfg.algo}")
    scenarios = parity_scenarios(cfg.task, args.episodes)
    wall = {int(r["step"]): r.get("wall_s") for r in read_metrics(run.path)}
    lqr = controllers.load("lqr")
    base_ok, base_err, _ = score(cfg.task, scenarios, lqr.act, args.sim)
    print(f"LQR: success {base_ok:.3f}, tracking error {base_err:.3f}")
    print("| checkpoint step | wall_s | success | tracking error | parity |")
    print("| --- | --- | --- | --- | --- |")
    metric, first = f"ppo_{cfg.task}_seconds_to_lqr_parity", None
    for ck in run.checkpoints():
        ok, err, _ = score(cfg.task, scenarios, policy_act(run, ck), args.sim)
        parity = ok >= base_ok and (cfg.task == "balance" or err <= base_err)
        t = wall.get(ck.step)
        shown = "?" if t is None else f"{t:.1f}"
        print(f"| {ck.step:,d} | {shown} | {ok:.3f} | {err:.3f} | {'yes' if parity else 'no'} |", flush=True)
        if parity and first is None:  # printed now: a timeout on the later checkpoints keeps it
            first = ck.step
            print(f"| {metric} | {shown} | s (launch to the first checkpoint at parity, step {ck.step:,d}) |")
    if first is None:
        print(f"| {metric} | not reached in {run.checkpoints()[-1].step:,d} env steps | s |")


if __name__ == "__main__":
    main()
