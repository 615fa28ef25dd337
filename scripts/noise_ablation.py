"""What each sensor's noise costs a controller: `twowheel eval` on a suite with named noises off.

    .venv/bin/python scripts/noise_ablation.py gravity,gyro eval checkpoints/shipped-drive-cpu lqr \
        --suite drive --sim mujoco --episodes 16 --out /tmp/no-gravity-gyro

The first argument names the obs_noise entries to zero (`all`: every one); the rest is a `twowheel`
command line. Only the suite's sensor noise changes: starts, model draws, latency and commands stay
the suite's, so its report lines up figure for figure with the unchanged suite's. Where a figure
falls to near its noise-free value, the sensor noise, not the control, is what costs it there. These
reports are diagnostics: the benchmark is the unchanged suite.
"""

from __future__ import annotations

import sys

from twowheel.train import cli
from twowheel.train.eval import scenarios


def main(argv: list[str]) -> int:
    noise = scenarios.SUITE_ENV.obs_noise
    if len(argv) < 2:
        print(
            f"noise_ablation: usage: NOISES TWOWHEEL-ARGS...; NOISES from {', '.join(noise)} or all",
            file=sys.stderr,
        )
        return 2
    off = set(noise) if argv[0] == "all" else set(argv[0].split(","))
    if unknown := off - set(noise):
        print(
            f"noise_ablation: no sensor noise named {', '.join(sorted(unknown))} "
            f"(the suite has {', '.join(noise)})",
            file=sys.stderr,
        )
        return 2
    quiet = [f"obs_noise.{k}=0.0" for k in noise if k in off]
    print(f"noise_ablation: --env {' '.join(quiet)}", file=sys.stderr)
    return cli.main([*argv[1:], "--env", *quiet])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
