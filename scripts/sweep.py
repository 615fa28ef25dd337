"""Train variants of one config, one after another or all at once, each scored against the LQR.

    python scripts/sweep.py CONFIG --out DIR [--deadline-s S] "NAME=KEY=VALUE KEY=VALUE" ... NAME= ...

For reward and hyperparameter experiments on the GPU, where one device call fits several short
trainings: each variant trains into DIR/NAME (its overrides after the config's; `NAME=` alone is the
config as it is), cut to what is left of the deadline, then meets the parity scenarios of
train/eval/parity.py on MJX (balance runs also the 30 s standing scenario, in the same batch: the
base's true drift and sway, which the tilt sweep cannot see). Prints one table (and writes DIR/sweep.md) as
variants finish, so a cut keeps the rows before it. A training past its share of the deadline is
stopped as Ctrl-C stops it (it checkpoints first) and scored on what it has. With --parallel every
variant trains at once on the one device (their compiles overlap; each gets a share of the GPU, so
wall_s is not the time alone), and the scoring follows, one after another.

Overrides are split on whitespace: write list values without spaces (`env.tracking_width=[0.5,0.25]`).
An existing DIR/NAME is skipped, never scored as this sweep's. Every variant is scored in the eval
suite's env (train/eval/scenarios.py: SUITE_ENV), as the LQR is: an env override that changes what the
policy observes (`reference_leash`, `obs_noise`) is scored outside the setting it trained in.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from twowheel.train import controllers
from twowheel.train.eval.evaluate import metrics
from twowheel.train.eval.parity import Figures, parity_scenarios, summarize
from twowheel.train.eval.rollout import run_suite
from twowheel.train.eval.scenarios import suite
from twowheel.train.runs.run_dir import RunDir, is_run_dir

SCORE_RESERVE_S = 90.0  # kept back from each training for its scoring (an MJX compile, rollouts)
STOP_GRACE_S = 60.0  # after SIGTERM, the time train gets to checkpoint and leave


def start(config: str, overrides: str, run_dir: Path) -> subprocess.Popen:
    """Launch one variant's training into `run_dir`, its output to DIR/NAME.log."""
    cmd = [sys.executable, "-m", "twowheel", "train", config, *overrides.split(), "--run-dir", str(run_dir)]
    with open(run_dir.with_suffix(".log"), "w") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)


def wait_all(procs: list[subprocess.Popen], stop_at: float) -> list[tuple[int | str, float]]:
    """(exit code or why stopped, seconds from now to its end) of each training; past `stop_at`
    (time.time()) the ones left are stopped the way Ctrl-C stops them (they checkpoint), then killed."""
    t0, ended = time.time(), {}
    while len(ended) < len(procs) and time.time() < stop_at:
        for i, proc in enumerate(procs):
            if i not in ended and proc.poll() is not None:
                ended[i] = (proc.returncode, time.time() - t0)
        time.sleep(0.5)
    late = [i for i in range(len(procs)) if i not in ended]
    for i in late:
        procs[i].terminate()  # train's SIGTERM handler saves a checkpoint at its next safe point
    for i in late:
        try:
            procs[i].wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            procs[i].kill()
            procs[i].wait()
        ended[i] = ("stopped at the deadline", time.time() - t0)
    return [ended[i] for i in range(len(procs))]


def scored(task_name: str, act, episodes: int, sim: str = "mjx") -> tuple[Figures, str]:
    """The parity figures (train/eval/parity.py) on `sim`, and "drift / sway" [m] over the suite's 30 s
    standing scenario (the base's true drift, and its rms distance about its mean place, which tells
    a rocking from a creep; balance's; blank for drive, which has none), from one batch of rollouts:
    one MJX compile, not two."""
    scenarios = parity_scenarios(task_name, episodes)
    standing = [sc for sc in suite(task_name, episodes) if sc.kind == "standing"]
    traces = run_suite(scenarios + standing, act, sim, seed=0)
    drift = ""
    if standing:
        row = metrics(standing[0], traces[standing[0].name])
        nan = float("nan")  # every episode fell
        drift = f"{row.get('drift_m', nan):.2f} / {row.get('sway_m', nan):.2f}"
    return summarize(scenarios, traces), drift


def variant_row(
    name: str, overrides: str, run_dir: Path, rc: int | str, wall_s: float, episodes: int
) -> tuple[str, str | None]:
    """Score one trained variant's newest checkpoint: (table row, task or None)."""
    status = f"exit {rc}" if isinstance(rc, int) else rc
    wall = f"{wall_s:.0f}" + ("" if rc == 0 else f" ({status})")  # launch to done
    run = RunDir.open(run_dir) if is_run_dir(run_dir) else None
    if run is None or not run.checkpoints():
        return f"| {name} | `{overrides}` | failed ({status}), no checkpoint | | | | | |", None
    scenarios = parity_scenarios(run.config.task, episodes)
    ck = run.checkpoints()[-1]
    f, drift = scored(run.config.task, controllers.checkpoint_policy(run, ck).act, episodes)
    cells = " ".join(
        f"{sc.name}: {s:.2f} {v:.2f}/{w:.2f}" for sc, s, (v, w) in zip(scenarios, f.success, f.rmse)
    )
    figures = f"{f.success_rate:.3f} | {f.error:.3f} | {drift}"
    row = f"| {name} | `{overrides}` | {ck.step:,d} | {wall} | {figures} | {cells} |"
    return row, run.config.task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("variants", nargs="+", help="'NAME=KEY=VALUE KEY=VALUE' (NAME= for the config as is)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--deadline-s", type=float, default=560.0)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument(
        "--parallel", action="store_true", help="train every variant at once on the one device, then score"
    )
    args = ap.parse_args()
    end = time.time() + args.deadline_s
    table = args.out / "sweep.md"
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [
        "| variant | overrides | env steps | wall_s | success | tracking error | standing drift / sway m "
        "| per scenario (v, w) |"
    ]
    lines.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
    todo = []  # (name, overrides, run dir) to train
    for variant in args.variants:
        name, _, overrides = variant.partition("=")
        if (args.out / name).exists():  # a run dir of an earlier sweep would be scored as this variant's
            lines.append(f"| {name} | `{overrides}` | skipped: {args.out / name} exists | | | | | |")
        else:
            todo.append((name, overrides, args.out / name))
    lqr_shown = False

    def add(row: str, task_name: str | None) -> None:
        nonlocal lqr_shown
        lines.append(row)
        if task_name and not lqr_shown:  # the LQR on the same scenarios, once, above the variants
            lqr = controllers.load("lqr").act
            f, drift = scored(task_name, lqr, args.episodes)
            lines.insert(2, f"| lqr | | | | {f.success_rate:.3f} | {f.error:.3f} | {drift} | |")
            lqr_shown = True
        table.write_text("\n".join(lines) + "\n")
        print("\n".join(lines), flush=True)

    for group in [todo] if args.parallel else [[v] for v in todo]:  # trained at once, scored in turn
        stop_at = end - SCORE_RESERVE_S * len(group)  # each variant keeps its scoring time back
        if stop_at - time.time() < 60:
            for name, overrides, _ in group:
                add(f"| {name} | `{overrides}` | skipped: {end - time.time():.0f} s left | | | | | |", None)
            continue
        ended = wait_all([start(args.config, overrides, run_dir) for _, overrides, run_dir in group], stop_at)
        for (name, overrides, run_dir), (rc, wall_s) in zip(group, ended):
            add(*variant_row(name, overrides, run_dir, rc, wall_s, args.episodes))
    if not todo:  # every variant skipped: the table of skips alone
        table.write_text("\n".join(lines) + "\n")
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
