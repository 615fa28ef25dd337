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

from twowheel.train import controllers
from twowheel.train.metrics import read_metrics
from twowheel.train.parity import checkpoint_policy, parity_scenarios, summarize
from twowheel.train.rollout import run_suite
from twowheel.train.runs import RunDir


def score(task_name: str, scenarios, act, sim: str) -> tuple[float, float, list[tuple[float, float]]]:
    """(success rate, tracking error or nan, [(speed, yaw-rate RMSE)] per scenario) of one controller."""
    return summarize(task_name, scenarios, run_suite(scenarios, act, sim, seed=0))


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
        ok, err, _ = score(cfg.task, scenarios, checkpoint_policy(run, ck).act, args.sim)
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
