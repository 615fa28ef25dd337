"""Where a launch's compile goes: each compiled program's trace, lowering and XLA compile seconds.

    python scripts/compile_breakdown.py CONFIG [KEY=VALUE ...] [--launches 2] [--cache DIR]

Each launch is `twowheel train CONFIG` in a process of its own (no export, no final eval), all on
one compilation cache folder (a fresh temporary one unless --cache names one), so the second
launch shows what the persistent cache keeps: a program it loads books its load time as compile.
Prints a markdown table, one row a program (a program compiled more than once sums its compiles;
a trace holds the traces of what it calls, so nested rows overlap), then each launch's
`compile_s`, `train_jit_s`, `step_compile_s`, launch-to-last-checkpoint seconds and env steps/s,
as metrics.jsonl logs them. Its figures hold beside a baseline on the same host.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

MIN_S = 0.5  # programs under this (trace + compile, first launch) share one row
EVENTS = {
    "jaxpr_trace_duration": "trace",
    "jaxpr_to_mlir_module_duration": "lower",
    "backend_compile_duration": "compile",
}


def child(config: str, overrides: list[str], out: Path) -> None:
    """One launch in this process; the programs' seconds and the last metrics row to `out`."""
    import jax

    from twowheel.train import cli, launch
    from twowheel.train.runs.metrics import read_metrics

    programs: dict[str, dict[str, float]] = defaultdict(lambda: dict.fromkeys(EVENTS.values(), 0.0))

    def listen(event: str, duration: float, fun_name: str = "?", **_) -> None:
        kind = EVENTS.get(event.rsplit("/", 1)[-1])
        if kind:  # compile events name jit(f), trace events f: one row for both
            name = fun_name.removeprefix("jit(").removeprefix("pmap(").removesuffix(")")
            programs[name][kind] += duration

    jax.monitoring.register_event_duration_secs_listener(listen)
    launch.finish = lambda run, result: None  # the training alone: export and eval are other programs
    run = Path(tempfile.mkdtemp()) / "run"
    t0 = time.time()
    code = cli.main(["train", config, *overrides, "--run-dir", str(run)])
    wall = time.time() - t0
    if code:
        sys.exit(code)
    out.write_text(json.dumps({"programs": programs, "last": read_metrics(run)[-1], "wall_s": wall}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    ap.add_argument("--launches", type=int, default=2)
    ap.add_argument("--cache", help="compilation cache folder (default: a fresh temporary one)")
    ap.add_argument("--child", metavar="JSON", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args.config, args.overrides, Path(args.child))
    cache = args.cache or tempfile.mkdtemp(prefix="jax_cache_")
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": cache}
    launches = []
    for i in range(args.launches):
        out = Path(tempfile.mkdtemp()) / f"launch{i}.json"
        cmd = [sys.executable, __file__, args.config, *args.overrides, "--child", str(out)]
        code = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL).returncode
        if code:  # its own line (a bad config, say) is on stderr already
            sys.exit(code)
        launches.append(json.loads(out.read_text()))
    first = launches[0]["programs"]
    names = sorted(first, key=lambda n: -(first[n]["compile"] + first[n]["trace"]))
    shown = [n for n in names if first[n]["compile"] + first[n]["trace"] >= MIN_S]
    heads = " | ".join(f"launch {i + 1} {k} s" for i in range(len(launches)) for k in ("trace", "compile"))
    print(f"| program | {heads} |")
    print("| --- |" + " ---: |" * 2 * len(launches))
    for label, group in [*((f"`{n}`", [n]) for n in shown), (f"{len(names) - len(shown)} others", None)]:
        cells = []
        for run in launches:
            progs = run["programs"]
            picked = group or [n for n in progs if n not in shown]
            for kind in ("trace", "compile"):
                cells.append(f"{sum(progs.get(n, {}).get(kind, 0.0) for n in picked):.2f}")
        print(f"| {label} | " + " | ".join(cells) + " |")
    print()
    print("| launch | compile_s | train_jit_s | step_compile_s | launch to last checkpoint s | env steps/s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for i, run in enumerate(launches):
        last = run["last"]
        keys = ("compile_s", "train_jit_s", "step_compile_s")
        row = [*(last[k] for k in keys), run["wall_s"], last["steps_per_s"]]
        print(f"| {i + 1} | " + " | ".join(f"{v:,.1f}" for v in row) + " |")


if __name__ == "__main__":
    main()
