"""How well any steady Kalman filter on `lqr`'s sensors can know the forward speed, per scheduled leg.

    .venv/bin/python scripts/estimator_floor.py [--gravity 0.02] [--gyro 0.05] [--wheel-speed 0.2]

Prints `| leg | unstable pole | design | perfect model |`: the raw speed reading's error (wheel speeds
plus gyro pitch rate, the sensor noise itself) over the steady-state filter's speed error, from the
Riccati solution of train/laws/estimator.py's design (its Q) and of the same filter with no process noise
at all (a model exact to the last bit). The second is a ceiling, not a tuning target: the pendulum's
unstable pole (|z| > 1) amplifies each step's estimation error faster than the noisy pitch, gyro and
wheel readings can average it away, so its mode keeps a variance of (|z|^2 - 1) times the noise on
it whatever Q says. The flags scale the env's obs_noise to ask what sensors 3x would need.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from twowheel.envs import default_config, robot
from twowheel.train.laws import kalman
from twowheel.train.laws.lqr import LQRPolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    base = default_config("balance")
    for name in ("gravity", "gyro", "wheel_speed"):
        parser.add_argument("--" + name.replace("_", "-"), type=float, default=base.obs_noise[name])
    args = parser.parse_args()
    noise = {**base.obs_noise, "gravity": args.gravity, "gyro": args.gyro, "wheel_speed": args.wheel_speed}
    cfg = dataclasses.replace(base, obs_noise=noise)
    model = robot.load_model()
    legs = LQRPolicy.build(model, robot.CONTROL_DT).schedule.legs
    print("| leg [m] | unstable pole |z| | design | perfect model |")
    print("|---|---|---|---|")
    for leg in legs:
        pole = np.abs(np.linalg.eigvals(kalman.design_at(model, leg, robot.CONTROL_DT, cfg)["ad"])).max()
        design = kalman.speed_ceiling(model, leg, robot.CONTROL_DT, cfg)
        exact = kalman.speed_ceiling(model, leg, robot.CONTROL_DT, cfg, exact=True)
        print(f"| {leg:.3f} | {pole:.3f} | {design:.2f} | {exact:.2f} |")


if __name__ == "__main__":
    main()
