"""`lqr`'s height reference at other acceleration bounds: height RMSE and success while the legs move.

    .venv/bin/python scripts/height_bounds.py --episodes 64 4/15/0.8 5/20/0.9 6/20/0.9

Each DOWN/UP/MARGIN sets train.laws.full_lqr's HEIGHT_ACCEL_DOWN, HEIGHT_ACCEL_UP [m/s^2] and
BRAKE_MARGIN, then runs the suite's track_height_change episodes on C MuJoCo (those of
`twowheel eval --suite all --episodes N`, noise seeds included) and prints one row per setting.
A diagnostic of how far the bounds can go before the unloaded wheels lose episodes
(docs/experiments.md E126); `lqr` keeps its own constants.
"""

from __future__ import annotations

import argparse

from twowheel.train import controllers
from twowheel.train.eval.evaluate import metrics
from twowheel.train.eval.rollout import run_suite
from twowheel.train.eval.scenarios import suite
from twowheel.train.laws import full_lqr

SCENARIO = "track_height_change"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bounds", nargs="+", metavar="DOWN/UP/MARGIN")
    ap.add_argument("--episodes", type=int, default=16)
    args = ap.parse_args()
    scenarios = suite("all", args.episodes)
    names = [sc.name for sc in scenarios]
    scenario = scenarios[names.index(SCENARIO)]
    # rollout seeds episode i of a batch with seed + i: this offset gives the full suite's episodes
    offset = sum(len(sc.episodes) for sc in scenarios[: names.index(SCENARIO)])
    print("| down [m/s^2] | up [m/s^2] | braking margin | success | height RMSE [m] | speed RMSE [m/s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for spec in args.bounds:
        down, up, margin = (float(v) for v in spec.split("/"))
        full_lqr.HEIGHT_ACCEL_DOWN, full_lqr.HEIGHT_ACCEL_UP, full_lqr.BRAKE_MARGIN = down, up, margin
        ctrl = controllers.load("lqr")
        m = metrics(scenario, run_suite([scenario], ctrl.act, "mujoco", offset, ctrl.reset)[SCENARIO])
        height, speed = m.get("height_rmse_m", float("nan")), m.get("speed_rmse_m_s", float("nan"))
        print(f"| {down:g} | {up:g} | {margin:g} | {m['success_rate']:.0%} | {height:.4f} | {speed:.3f} |")


if __name__ == "__main__":
    main()
