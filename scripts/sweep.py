"""Train variants of one config one after another, each against the LQR on its tracking scenarios.

    python scripts/sweep.py CONFIG --out DIR [--deadline-s S] "NAME=KEY=VALUE KEY=VALUE" ... NAME= ...

For reward and hyperparameter experiments on the GPU, where one device call fits several short
trainings: each variant trains into DIR/NAME (its overrides after the config's; `NAME=` alone is the
config as it is), cut to what is left of the deadline, then meets the parity scenarios of
scripts/bench_parity.py on MJX (balance runs also the 30 s standing scenario: the base's true drift,
which the tilt sweep cannot see). Prints one table (and writes DIR/sweep.md) as variants finish, so
a cut keeps the rows before it. A training past its share of the deadline is stopped as Ctrl-C
stops it (it checkpoints first) and scored on what it has.

Overrides are split on whitespace: write list values without spaces (`env.tracking_width=[0.5,0.25]`).
An existing DIR/NAME is skipped, never scored as this sweep's. Every variant is scored in the eval
suite's env (train/evaluate.py: SUITE_ENV), as the LQR is: an env override that changes what the
policy observes (`reference_leash`, `obs_noise`) is scored outside the setting it trained in.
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
from train.evaluate import metrics, run_suite, suite  # noqa: E402
from train.runs import RunDir, is_run_dir  # noqa: E402

SCORE_RESERVE_S = 90.0  # kept back from each training for its scoring (an MJX compile, rollouts)
STOP_GRACE_S = 60.0  # after SIGTERM, the time train gets to checkpoint and leave


def train_until(cmd: list[str], log: Path, budget_s: float) -> int | str:
    """Run one training; past `budget_s`, stop it the way Ctrl-C does (it checkpoints), then kill."""
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        try:
            return proc.wait(timeout=max(budget_s, 1.0))
        except subprocess.TimeoutExpired:
            proc.terminate()  # train's SIGTERM handler saves a checkpoint at its next safe point
            try:
                proc.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            return "stopped at the deadline"


def standing_drift(task_name: str, act, episodes: int) -> str:
    """Balance: mean true drift [m] of the base over the 30 s standing scenario on MJX; else blank."""
    if task_name != "balance":
        return ""
    standing = [sc for sc in suite("balance", episodes) if sc.kind == "standing"]
    row = metrics(standing[0], run_suite(standing, act, "mjx", seed=0)[standing[0].name])
    return f"{row.get('drift_m', float('nan')):.2f}"  # nan: every episode fell


def variant_row(
    config: str, name: str, overrides: str, run_dir: Path, budget_s: float, episodes: int
) -> tuple[str, str | None]:
    """Train one variant into `run_dir` and score its newest checkpoint: (table row, task or None)."""
    t0 = time.time()
    cmd = [sys.executable, "-m", "train", "train", config, *overrides.split(), "--run-dir", str(run_dir)]
    rc = train_until(cmd, run_dir.with_suffix(".log"), budget_s)
    status = f"exit {rc}" if isinstance(rc, int) else rc
    wall = f"{time.time() - t0:.0f}" + ("" if rc == 0 else f" ({status})")  # launch to done
    run = RunDir.open(run_dir) if is_run_dir(run_dir) else None
    if run is None or not run.checkpoints():
        return f"| {name} | `{overrides}` | failed ({status}), no checkpoint | | | | | |", None
    scenarios = parity_scenarios(run.config.task, episodes)
    ck = run.checkpoints()[-1]
    act = policy_act(run, ck)
    ok, err, per = score(run.config.task, scenarios, act, "mjx")
    drift = standing_drift(run.config.task, act, episodes)
    cells = " ".join(f"{sc.name}: {v:.2f}/{w:.2f}" for sc, (v, w) in zip(scenarios, per))
    row = f"| {name} | `{overrides}` | {ck.step:,d} | {wall} | {ok:.3f} | {err:.3f} | {drift} | {cells} |"
    return row, run.config.task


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
    lines = [
        "| variant | overrides | env steps | wall_s | success | tracking error | standing drift m "
        "| per scenario (v, w) |"
    ]
    lines.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
    lqr_shown = False
    for variant in args.variants:
        name, _, overrides = variant.partition("=")
        run_dir = args.out / name
        left = end - time.time() - SCORE_RESERVE_S
        if run_dir.exists():  # a run dir of an earlier sweep would be scored as this variant's
            lines.append(f"| {name} | `{overrides}` | skipped: {run_dir} exists | | | | | |")
        elif left < 60:
            shown = f"{left + SCORE_RESERVE_S:.0f}"
            lines.append(f"| {name} | `{overrides}` | skipped: {shown} s left | | | | | |")
        else:
            row, task_name = variant_row(args.config, name, overrides, run_dir, left, args.episodes)
            lines.append(row)
            if task_name and not lqr_shown:  # the LQR on the same scenarios, once, above the variants
                lqr = controllers.load("lqr").act
                ok, err, _ = score(task_name, parity_scenarios(task_name, args.episodes), lqr, "mjx")
                drift = standing_drift(task_name, lqr, args.episodes)
                lines.insert(2, f"| lqr | | | | {ok:.3f} | {err:.3f} | {drift} | |")
                lqr_shown = True
        table.write_text("\n".join(lines) + "\n")
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
