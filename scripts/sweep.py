"""Train variants of one config one after another, each against the LQR on its tracking scenarios.

    python scripts/sweep.py CONFIG --out DIR [--deadline-s S] "NAME=KEY=VALUE KEY=VALUE" ... NAME= ...

For reward and hyperparameter experiments on the GPU, where one device call fits several short
trainings: each variant trains into DIR/NAME (its overrides after the config's; `NAME=` alone is the
config as it is), cut to what is left of the deadline, then meets the parity scenarios of
scripts/bench_parity.py on MJX. Prints one table (and writes DIR/sweep.md) as variants finish, so
a cut keeps the rows before it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # bench_parity sits beside this script

from bench_parity import parity_scenarios, policy_act, score  # noqa: E402

from train import controllers  # noqa: E402
from train.runs import RunDir  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("variants", nargs="+", help="'NAME=KEY=VALUE KEY=VALUE' (NAME= for the config as is)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--deadline-s", type=float, default=560.0)
    ap.add_argument("--episodes", type=int, default=8)
    args = ap.parse_args()
    end = time.time() + args.deadline_s
    table = args.out / "sweep.md"
    args.out.mkdir(parents=True, exist_ok=True)
    lines = ["| variant | overrides | env steps | wall_s | success | tracking error | per scenario (v, w) |"]
    lines.append("| --- | --- | --- | --- | --- | --- | --- |")
    lqr = None
    for variant in args.variants:
        name, _, overrides = variant.partition("=")
        run_dir = args.out / name
        cmd = [sys.executable, "-m", "train", "train", args.config, *filter(None, overrides.split())]
        cmd += ["--run-dir", str(run_dir)]
        left = end - time.time()
        if left < 60:
            print(f"[sweep] {name}: skipped, {left:.0f} s left", flush=True)
            break
        t0 = time.time()
        with open(args.out / f"{name}.log", "w") as log:
            try:
                rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=left).returncode
            except subprocess.TimeoutExpired:
                rc = "timeout"  # scored on its newest checkpoint, if any
        wall = f"{time.time() - t0:.0f}" + ("" if rc == 0 else f" (exit {rc})")  # launch to done
        run = RunDir.open(run_dir) if (run_dir / "config.yaml").exists() else None
        if run is None or not run.checkpoints():
            lines.append(f"| {name} | `{overrides}` | failed (exit {rc}), no checkpoint | | | | |")
            table.write_text("\n".join(lines) + "\n")
            continue
        scenarios = parity_scenarios(run.config.task, args.episodes)
        if lqr is None:
            lqr = score(run.config.task, scenarios, controllers.load("lqr").act, "mjx")
            lines.insert(2, f"| lqr | | | | {lqr[0]:.3f} | {lqr[1]:.3f} | |")
        ck = run.checkpoints()[-1]
        ok, err, per = score(run.config.task, scenarios, policy_act(run, ck), "mjx", per_scenario=True)
        cells = " ".join(f"{v:.2f}/{w:.2f}" for v, w in per)
        lines.append(f"| {name} | `{overrides}` | {ck.step:,d} | {wall} | {ok:.3f} | {err:.3f} | {cells} |")
        table.write_text("\n".join(lines) + "\n")
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
