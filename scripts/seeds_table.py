"""One training seed per column, median (range) across them, the baseline beside: a BENCHMARKS seeds table.

    python scripts/seeds_table.py RUN [RUN ...] [--baseline lqr] [--report eval/report.json]
    python scripts/seeds_table.py --designs REPORT.json[,REPORT.json...] "LABEL=NAME,NAME,..." ...

The second form compares designs: reports of the same episodes (`twowheel eval RUN ... --out DIR`
with one suite, sim, episode count and seed; `lqr lqr-raw` in at least one, equal wherever twice)
hold every seed of every design, and each LABEL's column is the median (range) over its runs
NAMEs (the reports' controller names: the run directories' names), then every classical baseline.

Each RUN is a run directory whose report (`twowheel eval RUN lqr ... --out RUN/eval`) holds that run
and the baseline on the same episodes (the eval's seed fixes starts, pushes, commands and noise, so
every seed's report has the same baseline figures; the first report's are shown). Prints one row per
scenario figure that every run has: success rates, settling, drift, sway, pitch RMS, pushes, tracking
RMSEs.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

from twowheel.train.controllers import CLASSICAL
from twowheel.train.eval.report import ROWS as REPORT_ROWS

# The figures the targets are stated in, labelled and formatted as the report's table has them.
TARGET_FIGURES = (
    "success_rate",
    "settling_time_s",
    "max_recoverable_tilt_deg",
    "max_recovered_push_m_s",
    "drift_m",
    "sway_m",
    "pitch_rms_deg",
    "roll_rmse_deg",
    "speed_rmse_m_s",
    "yaw_rate_rmse_rad_s",
    "height_rmse_m",
)
FIGURES = tuple(row for row in REPORT_ROWS if row[0] in TARGET_FIGURES)


def policy_results(report: dict, where: str) -> dict:
    """The results of the one trained controller in a report (the others are classical)."""
    trained = [name for name in report["results"] if name not in CLASSICAL]
    if len(trained) != 1:
        raise ValueError(f"{where}: expected one trained controller beside {list(CLASSICAL)}, got {trained}")
    return report["results"][trained[0]]


def spread(values: list[float], fmt: str) -> str:
    """`median (min-max)`, or the one value where every seed agrees."""
    lo, mid, hi = min(values), statistics.median(values), max(values)
    if fmt.format(lo) == fmt.format(hi):
        return fmt.format(mid)
    return f"{fmt.format(mid)} ({fmt.format(lo)}-{fmt.format(hi)})"


def same_episodes(reports: list[dict]) -> None:
    """ValueError unless every report ran one suite, sim, episode count and seed: a table across
    sims or episode sets compares nothing."""
    for key in ("suite", "sim", "episodes", "seed"):
        seen = sorted({str(r["meta"].get(key)) for r in reports})
        if len(seen) > 1:
            raise ValueError(f"the reports differ in {key}: {seen}; evaluate every run alike")


def table(reports: dict[str, dict], baseline: str) -> list[str]:
    """Markdown rows: one column per named report, median (range), the first report's baseline."""
    same_episodes(list(reports.values()))
    first = next(iter(reports))
    if baseline not in reports[first]["results"]:
        raise ValueError(f"{first}: no {baseline} results to compare against")
    mine = [policy_results(r, name) for name, r in reports.items()]
    base = reports[first]["results"][baseline]
    rows = [
        f"| scenario | figure | {' | '.join(reports)} | median (range) | {baseline} |",
        "| --- | --- |" + " --- |" * (len(reports) + 2),
    ]
    for scenario in base:
        for key, label, fmt in FIGURES:
            values = [m.get(scenario, {}).get(key) for m in mine]
            if any(v is None for v in values):
                continue
            ref = base[scenario].get(key)
            cells = " | ".join(fmt.format(v) for v in values)
            shown = "" if ref is None else fmt.format(ref)
            rows.append(f"| {scenario} | {label} | {cells} | {spread(values, fmt)} | {shown} |")
    return rows


def design_table(report: dict, designs: dict[str, list[str]]) -> list[str]:
    """Markdown rows: one column per design, median (range) over its runs in `report`, then the
    report's classical baselines."""
    results = report["results"]
    missing = [n for names in designs.values() for n in names if n not in results]
    if missing:
        raise ValueError(f"the report has no results for {missing}; it has {list(results)}")
    bases = [b for b in CLASSICAL if b in results]
    rows = [
        f"| scenario | figure | {' | '.join(designs)} | {' | '.join(bases)} |",
        "| --- | --- |" + " --- |" * (len(designs) + len(bases)),
    ]
    for scenario in results[next(iter(designs.values()))[0]]:
        for key, label, fmt in FIGURES:
            cells = []
            for names in designs.values():
                values = [results[n].get(scenario, {}).get(key) for n in names]
                cells.append("" if any(v is None for v in values) else spread(values, fmt))
            if not any(cells):
                continue
            refs = [results[b].get(scenario, {}).get(key) for b in bases]
            shown = ["" if v is None else fmt.format(v) for v in refs]
            rows.append(f"| {scenario} | {label} | {' | '.join(cells + shown)} |")
    return rows


def agree(a, b) -> bool:
    """One controller's results in two reports, equal up to float rounding: reports made at other
    commits sum the same episodes in another order, and an episode that loses its balance grows
    that to ~1e-5 (another set of episodes differs in the first digits). A report of a suite that
    has since grown lacks the newer scenarios and figures: they agree on what both hold."""
    if isinstance(a, dict) and isinstance(b, dict):
        common = a.keys() & b.keys()
        return bool(common) and all(agree(a[k], b[k]) for k in common)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(agree(x, y) for x, y in zip(a, b))
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=1e-3, abs_tol=1e-9)
    return a == b


def merged(reports: list[dict]) -> dict:
    """One report of several made on the same episodes: their results side by side."""
    same_episodes(reports)
    results: dict = {}
    for r in reports:  # a controller in two reports (lqr beside each run) must agree: same episodes
        twice = set(results) & set(r["results"])
        if differ := [k for k in twice if not agree(results[k], r["results"][k])]:
            raise ValueError(f"{sorted(differ)} differ between two reports")
        for name, scenarios in r["results"].items():  # what either holds, per scenario and figure
            mine = results.setdefault(name, {})
            for scenario, figures in scenarios.items():
                mine[scenario] = {**figures, **mine.get(scenario, {})}
    return {"meta": reports[0]["meta"], "results": results}


def designs_main(report_paths: str, specs: list[str]) -> int:
    """The --designs form: reports of the same episodes, LABEL=NAME,... columns."""
    paths = [Path(p) for p in report_paths.split(",")]
    if missing := [str(p) for p in paths if not p.is_file()]:
        print(f"seeds_table: no report at {', '.join(missing)}", file=sys.stderr)
        return 2
    designs = {}
    for spec in specs:
        label, _, names = spec.partition("=")
        if not label or not names:
            print(f"seeds_table: {spec!r}: a design is LABEL=NAME,NAME,...", file=sys.stderr)
            return 2
        designs[label] = names.split(",")
    try:
        report = merged([json.loads(p.read_text()) for p in paths])
        print("\n".join(design_table(report, designs)))
    except ValueError as e:
        print(f"seeds_table: {e}", file=sys.stderr)
        return 2
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run directories, or with --designs LABEL=NAME,... specs")
    ap.add_argument("--baseline", default="lqr", choices=CLASSICAL)
    ap.add_argument("--report", default="eval/report.json", help="the report's path inside each run")
    ap.add_argument("--designs", metavar="REPORTS", help="comma-separated report.json files")
    args = ap.parse_args()
    if args.designs is not None:
        return designs_main(args.designs, args.runs)
    reports = {}
    for run in map(Path, args.runs):
        path = run / args.report
        if not path.is_file():
            out = run / Path(args.report).parent
            print(
                f"seeds_table: {path}: no report (twowheel eval {run} {args.baseline} --out {out})",
                file=sys.stderr,
            )
            return 2
        reports[run.name] = json.loads(path.read_text())
    if len(reports) < len(args.runs):
        print(
            "seeds_table: two runs share a directory name: the columns would not tell them apart",
            file=sys.stderr,
        )
        return 2
    try:
        print("\n".join(table(reports, args.baseline)))
    except ValueError as e:
        print(f"seeds_table: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
