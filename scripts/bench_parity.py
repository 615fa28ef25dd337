"""Time from launch to LQR parity: every checkpoint of a run against the LQR on the parity scenarios.

    python scripts/bench_parity.py RUN_DIR [--episodes N] [--sim mjx|mujoco]

Parity as train/eval/parity.py has it: balance, a success rate at least the LQR's on the tilt sweep and
on each push sweep; drive, no more falls than the LQR and a tracking error (speed RMSE [m/s] +
yaw-rate RMSE [rad/s], mean over the four tracking scenarios) at or below its. The clock is
`wall_s` of the run's metrics.jsonl at the checkpoint's step (seconds since launch, compiles
included), so train with `keep_checkpoints` large enough to keep every eval's checkpoint.
Prints one table and the `ppo_<task>_seconds_to_lqr_parity` row for BENCHMARKS.md.
"""

from __future__ import annotations

import argparse

from twowheel.train import controllers
from twowheel.train.eval.parity import Figures, parity_scenarios, summarize
from twowheel.train.eval.rollout import run_suite
from twowheel.train.runs.metrics import read_metrics
from twowheel.train.runs.run_dir import RunDir


def score(scenarios, act, sim: str) -> Figures:
    """The parity figures of one controller."""
    return summarize(scenarios, run_suite(scenarios, act, sim, seed=0))


def shown(f: Figures) -> str:
    """Success rates per scenario and the tracking error, as table cells."""
    return f"{' / '.join(f'{v:.2f}' for v in f.success)} | {f.error:.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--sim", default="mjx", choices=("mjx", "mujoco"))
    args = ap.parse_args()
    run = RunDir.open(args.run)
    cfg = run.config
    scenarios = parity_scenarios(cfg.task, args.episodes)
    wall = {int(r["step"]): r.get("wall_s") for r in read_metrics(run.path)}
    lqr = controllers.load("lqr")
    base = score(scenarios, lqr.act, args.sim)
    names = " / ".join(sc.name for sc in scenarios)
    print(f"| checkpoint step | wall_s | success ({names}) | tracking error | parity |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| lqr | | {shown(base)} | |")
    metric, first = f"ppo_{cfg.task}_seconds_to_lqr_parity", None
    for ck in run.checkpoints():
        mine = score(scenarios, controllers.checkpoint_policy(run, ck).act, args.sim)
        parity = mine.at_parity_with(base)
        t = wall.get(ck.step)
        clock = "?" if t is None else f"{t:.1f}"
        print(f"| {ck.step:,d} | {clock} | {shown(mine)} | {'yes' if parity else 'no'} |", flush=True)
        if parity and first is None:  # printed now: a timeout on the later checkpoints keeps it
            first = ck.step
            print(f"| {metric} | {clock} | s (launch to the first checkpoint at parity, step {ck.step:,d}) |")
    if first is None:
        print(f"| {metric} | not reached in {run.checkpoints()[-1].step:,d} env steps | s |")


if __name__ == "__main__":
    main()
