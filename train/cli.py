"""Layer 5: the `twowheel` command line: model | train | eval | export (README.md, Commands).

`main(argv)` runs one command; the `twowheel` script and `python -m twowheel` reach it through
twowheel/__main__.py, which first picks the GL backend mujoco renders with.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from ..envs import tasks
from .agents import memory
from .config import ConfigError, env_overrides, load_config, registry
from .controllers import ControllerError, load
from .eval import evaluate
from .eval.scenarios import suite_env, suite_names, suite_task
from .runs.atomic import DiskFull, disk_full
from .runs.lock import LOCK, LockError, owning
from .runs.run_dir import RunDir, RunDirError, default_run_dir, latest_run_dir

DEBUG_ENV = "TWOWHEEL_DEBUG"
CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"
CACHE_MIN_S_ENV = "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"
# XLA's C++ log (absl/TSL) goes to stderr; level 3 keeps its INFO, WARNING and ERROR lines off it
XLA_LOG_ENV = "TF_CPP_MIN_LOG_LEVEL"


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _import_mjx_quietly() -> None:
    """Import mujoco.mjx with its stdout held back, for the commands that load it.

    At import MJX probes for its optional Warp backend and prints "Failed to import warp" where
    warp-lang is absent, as it is here by design (this stack runs MJX's JAX backend): two lines
    a user can do nothing about. The probe's result is MJX's own.
    """
    with contextlib.redirect_stdout(io.StringIO()):
        import mujoco.mjx  # noqa: F401  (lazy: jax loads for the commands that need it)


def _model(args: argparse.Namespace) -> None:
    # lazy: sympy's derivation and scipy's Riccati solvers load for `model` only
    from ..envs import default_config, dynamics, full_dynamics, robot
    from .laws import full_lqr, kalman, lqr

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
    est = kalman.design_at(model, leg, dt, default_config(tasks.DEFAULT))
    est_poles = kalman.estimator_poles(est["ad"], est["c"], est["gain"])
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
        "L": est["gain"].tolist(),
        "estimator_poles": [[float(z.real), float(z.imag)] for z in est_poles],
        "measurements": list(kalman.MEASUREMENTS),
        "estimate": list(kalman.ESTIMATE),  # the filter's states, L's rows
    }
    # The full model (legs and roll free) at that height, and `lqr`'s one law on it.
    full = full_lqr.joint_design(robot.legged_params(model), leg, dt)
    out["full"] = {
        "state": [*full_dynamics.STATE, "height_integral"],
        "inputs": list(full_dynamics.INPUTS),
        "A": full["A"].tolist(),
        "B": full["B"].tolist(),
        "K": full["K"].tolist(),
        "poles": [[float(z.real), float(z.imag)] for z in full["poles"]],
        "L": est["gain"].tolist(),  # the wheels' Kalman filter; the legs read encoders and the IMU's roll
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
    print(f"\nmeasurements y = {', '.join(kalman.MEASUREMENTS)}")
    print(f"estimate z = {', '.join(kalman.ESTIMATE)}")
    print(f"L (steady-state Kalman gain, z = z_prior + L (y - C z_prior)) =\n{est['gain']}")
    print(f"\nestimator poles (z-plane): {np.round(est_poles, 4)}")
    print(f"  |z| max = {np.abs(est_poles).max():.4f} (stable if < 1)")
    f = out["full"]
    print(f"\nfull model (legs and roll free): state {', '.join(f['state'][:10])}")
    print(f"inputs {', '.join(f['inputs'])}\nA =\n{full['A']}\n\nB =\n{full['B']}")
    print(f"\nK (lqr: the planar LQR on the wheels, the legs' LQR; + height_integral) =\n{full['K']}")
    print(f"\nclosed-loop poles (z-plane): {np.round(full['poles'], 4)}")
    print(f"  |z| max = {np.abs(full['poles']).max():.4f} (stable if < 1)")


def _train(args: argparse.Namespace) -> int:
    with contextlib.ExitStack() as held:
        try:
            cfg = load_config(args.config, args.overrides)  # validated before anything compiles
            memory.check(cfg, args.config, args.overrides)  # and sized against this machine's memory
            path = args.run_dir
            if path is None and args.resume:
                path = latest_run_dir(args.config)
                if path is None:
                    raise UsageError(
                        f"--resume: no earlier run of {args.config} under checkpoints/; pass --run-dir"
                    )
            path = Path(path or default_run_dir(args.config))
            held.enter_context(owning(path))  # one process per run directory, until it returns
            run = RunDir.create(path, cfg, resume=args.resume, keep=cfg.keep_checkpoints)
            if registry.algo(cfg.algo).sim == "mjx":
                _import_mjx_quietly()
            from . import launch  # lazy: torch and the backends load once the config is valid

            restore = launch.restore_point(cfg, run)
        except (ConfigError, LockError, RunDirError) as e:
            raise UsageError(str(e)) from None
        return launch.train(cfg, run, restore)


def _controllers(args_list: list[str]) -> list:
    try:
        ctrls = [load(a) for a in args_list]
    except ControllerError as e:
        raise UsageError(str(e)) from None
    seen: dict[str, int] = {}
    for c in ctrls:  # report columns need distinct names
        seen[c.name] = seen.get(c.name, 0) + 1
        if seen[c.name] > 1:
            c.name = f"{c.name}#{seen[c.name]}"
    return ctrls


def _unwritable(path: Path, file: bool = False) -> str | None:
    """Why `path` (a directory, or with `file` a file) can't be made or written, or None: the OS's own
    reason, naming the path it refused. Probes make and remove what the command would make first."""
    target = path.parent if file and path.exists() else path  # a file is replaced from beside it
    base = target
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        return f"{base} is a file, not a directory"
    part = base if base == target else base / target.relative_to(base).parts[0]
    try:
        if part == base:  # what root can't write either: /proc, a read-only mount
            os.rmdir(tempfile.mkdtemp(prefix=".twowheel-probe-", dir=base))
        elif file and part == path:
            os.close(os.open(part, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            os.unlink(part)
        else:
            os.mkdir(part)
            os.rmdir(part)
    except OSError as e:
        return f"cannot {'write in' if part == base else 'create'} {part}: {e.strerror or e}"
    return None


def _fresh_dir(path: Path, flag: str, force: bool) -> None:
    """Refuse an output directory that holds files (unless `force`) or that can't be written."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {path}: is a file; choose a directory")
    if not force and path.exists() and any(p.name != LOCK for p in path.iterdir()):  # a held one: owning
        raise UsageError(
            f"{flag} {path}: already exists and is not empty; choose a new directory or pass --force"
        )
    if (why := _unwritable(path)) is not None:
        raise UsageError(f"{flag} {path}: {why}")


def _fresh_file(path: Path, flag: str, force: bool) -> None:
    """Refuse an output file that exists (unless `force`) or whose directory can't be written."""
    if path.is_dir():
        raise UsageError(f"{flag} {path}: is a directory; name a file")
    if not force and path.exists():
        raise UsageError(f"{flag} {path}: already exists; choose another path or pass --force to replace it")
    if (why := _unwritable(path, file=True)) is not None:
        raise UsageError(f"{flag} {path}: {why}")


def _eval(args: argparse.Namespace) -> None:
    if args.episodes < 1:
        raise UsageError(f"--episodes {args.episodes}: must be at least 1")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be at least 0")
    try:
        # checked before anything loads or is written, on the plant of the suite's task (robust's
        # and all's: the default task's, as the controllers that pick theirs are not loaded yet)
        base = suite_env({}, suite_task(args.suite, []).name).env
        _, plant = env_overrides(base, args.env)
    except ConfigError as e:
        raise UsageError(str(e)) from None
    out = Path(args.out or f"reports/eval-{time.strftime('%Y%m%d-%H%M%S')}")
    _fresh_dir(out, "--out", args.force)
    with contextlib.ExitStack() as held:
        try:
            held.enter_context(owning(out))  # one eval per report directory, as one train per run dir
        except LockError as e:
            raise UsageError(f"--out {e}") from None
        if args.sim == "mjx" or any(Path(c).is_dir() for c in args.controllers):  # MJX, or brax runs
            _import_mjx_quietly()
        ctrls = _controllers(args.controllers)
        evaluate.evaluate(
            ctrls,
            args.suite,
            args.sim,
            args.episodes,
            out,
            video=args.video,
            seed=args.seed,
            env_overrides=plant,
        )


def _export(args: argparse.Namespace) -> None:
    from .controllers.export import export  # lazy: torch loads for `export` only

    run_dir = Path(args.run_dir)
    out = Path(args.out) if args.out else (run_dir / "policy.pt2" if run_dir.is_dir() else Path("lqr.pt2"))
    _fresh_file(out, "--out" if args.out else "output", args.force)
    if run_dir.is_dir():  # a run: brax's runs load MJX with brax
        _import_mjx_quietly()
    (ctrl,) = _controllers([args.run_dir])
    try:
        meta = export(ctrl, out)
    except ControllerError as e:
        raise UsageError(str(e)) from None
    print(f"[export] {ctrl.name} ({meta['kind']}) -> {out} (+ {out}.json)")


def _command(sub, common: argparse.ArgumentParser, name: str, **kwargs) -> argparse.ArgumentParser:
    """A subcommand's parser, with the options every command takes (--debug)."""
    return sub.add_parser(name, parents=[common], **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twowheel", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug",
        action="store_true",
        help=f"print the traceback of an unexpected error and XLA's own log lines (or set {DEBUG_ENV}=1)",
    )
    p = _command(
        sub, common, "model", help="analytic Lagrange model, linearization and LQR at a leg extension"
    )
    p.add_argument("--leg", type=float, help="leg slide-joint position [m] (default: mid-range)")
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    p.set_defaults(func=_model)

    p = _command(sub, common, "train", help="train from a YAML config; writes a run directory")
    p.add_argument("config", help="YAML config, e.g. configs/balance.yaml")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="override any config field")
    p.add_argument("--run-dir", help="run directory (default: checkpoints/<config>-<time>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir (or the latest)")
    p.set_defaults(func=_train)

    p = _command(
        sub, common, "eval", help="run controllers on the same scenarios; writes a side-by-side report"
    )
    p.add_argument(
        "controllers",
        nargs="+",
        metavar="CONTROLLER",
        help="run directory, policy.pt2, lqr, lqr-planar or lqr-raw",
    )
    p.add_argument("--suite", choices=suite_names(), default=tasks.get(tasks.DEFAULT).own_suite)
    p.add_argument("--sim", choices=("mjx", "mujoco"), default="mjx")
    p.add_argument("--episodes", type=int, default=8, help="episodes per swept value (default 8)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="draws the episodes (starts, pushes, noise); another seed, other ones",
    )
    p.add_argument(
        "--env",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="set env config fields of the plant every scenario runs on, e.g. friction=[0.5,0.5]",
    )
    p.add_argument("--out", help="report directory (default: reports/eval-<time>)")
    p.add_argument("--video", action="store_true", help="also render MP4s (headless)")
    p.add_argument("--force", action="store_true", help="write into an --out directory that holds files")
    p.set_defaults(func=_eval)

    p = _command(sub, common, "export", help="write a torch policy that needs nothing but torch")
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory (or lqr, lqr-planar, lqr-raw)")
    p.add_argument("--out", help="output path (default: RUN_DIR/policy.pt2)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_export)
    return parser


def default_compile_cache() -> None:
    """Give JAX's persistent compilation cache the user's cache folder, unless one is chosen already.

    A repeat launch of the same shapes then loads its programs, the training step among them,
    instead of compiling them (docs/perf.md, "Repeat launches"); it still traces them. Programs
    that compile in under JAX's default second are kept too: a launch compiles about a hundred
    of them (random draws, the normalizer), 4-5 s together on 2 CPU cores.
    JAX_COMPILATION_CACHE_DIR moves it; JAX_ENABLE_COMPILATION_CACHE=false turns it off. Set before
    jax is imported, which reads it then.
    """
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    os.environ.setdefault(CACHE_ENV, os.path.join(base, "twowheel", "jax"))
    os.environ.setdefault(CACHE_MIN_S_ENV, "0")


def main(argv: list[str] | None = None) -> int:
    default_compile_cache()
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        # KEY=VALUE overrides may come after --run-dir/--resume too (argparse stops at options).
        if extra and args.command == "train" and all("=" in e and not e.startswith("-") for e in extra):
            args.overrides += extra
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as e:  # argparse already printed its one-line usage error
        return int(e.code or 0)
    debug = args.debug or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    if not debug:  # read when jax first logs: a cache hit's "Assume version compatibility" and the like
        os.environ.setdefault(XLA_LOG_ENV, "3")
    try:
        return args.func(args) or 0
    except (UsageError, DiskFull) as e:
        print(f"twowheel {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"twowheel {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug or a failing system, not bad input: one line, traceback on request
        if isinstance(e, OSError) and (full := disk_full(e, e.filename)) is not None:
            print(f"twowheel {args.command}: {full}", file=sys.stderr)  # a library's writer (tensorboard)
            return 2
        if debug:
            traceback.print_exc()
        first = (str(e).strip().splitlines() or [""])[0]
        hint = "" if debug else f" (rerun with --debug or {DEBUG_ENV}=1 for the traceback)"
        print(
            f"twowheel {args.command}: unexpected error: {type(e).__name__}: {first}{hint}", file=sys.stderr
        )
        return 1
