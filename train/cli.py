"""`twowheel` command line: model | train | eval | export (see shared INTERFACE.md)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _model(args: argparse.Namespace) -> None:
    from envs import dynamics, robot
    from train import lqr

    model = robot.load_model()
    lo, hi = robot.leg_range(model)
    leg = args.leg if args.leg is not None else 0.5 * (lo + hi)
    if not lo <= leg <= hi:
        raise UsageError(f"--leg {leg}: outside the leg joint range [{lo}, {hi}] m")
    params = robot.params_at(model, leg)
    a, b = dynamics.linearize(params)
    dt = robot.CONTROL_DT
    k = lqr.lqr_gain(a, b, dt)
    poles = lqr.closed_loop_poles(a, b, k, dt)
    out = {
        "mjcf": str(robot.MJCF_PATH),
        "leg": leg,
        "params": params.as_dict(),
        "state": list(dynamics.STATE),
        "inputs": list(dynamics.INPUTS),
        "A": a.tolist(),
        "B": b.tolist(),
        "K": k.tolist(),
        "poles": [[float(z.real), float(z.imag)] for z in poles],
        "dt": dt,
    }
    if args.json:
        print(json.dumps(out))
        return
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    print(f"MJCF: {out['mjcf']}\nleg extension: {leg:.4f} m\n\nparameters:")
    for name, value in out["params"].items():
        print(f"  {name:20s} {value:.6g}")
    print(f"\nstate x = {', '.join(dynamics.STATE)}\ninputs u = {', '.join(dynamics.INPUTS)}")
    print(f"\nA (continuous) =\n{a}\n\nB (continuous) =\n{b}")
    print(f"\nK (discrete LQR at dt = {dt} s, u = -K (x - x_ref)) =\n{k}")
    print(f"\nclosed-loop poles (z-plane): {np.round(poles, 4)}")
    print(f"  |z| max = {np.abs(poles).max():.4f} (stable if < 1)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twowheel", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("model", help="analytic Lagrange model, linearization and LQR at a leg extension")
    p.add_argument("--leg", type=float, help="leg slide-joint position [m] (default: mid-range)")
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    p.set_defaults(func=_model)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    try:
        args.func(args)
    except UsageError as e:
        print(f"twowheel {args.command}: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
