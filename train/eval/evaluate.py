"""`twowheel eval`: every controller on the same scenarios (train/eval/scenarios.py), rolled out in MJX or
C MuJoCo (train/eval/rollout.py), scored here, written by train/eval/report.py."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ...envs import randomize, robot, tasks
from ...envs.config import EnvConfig
from ...envs.scenario import Scenario
from ..config import registry
from ..controllers.base import Controller
from ..runs import atomic
from . import report
from .rollout import mujoco_warnings, run_suite
from .scenarios import (
    DRIFT_FROM_S,
    ROBUST_KICK_S,
    ROBUST_STEP_S,
    SUITE_OVERRIDES,
    Plant,
    suite,
    suite_env,
    suite_task,
)

SETTLE_DEG = 2.0  # settled once |pitch| stays below this
MUJOCO_LOG = "mujoco.log"  # C MuJoCo's warnings, in the report directory


def _rms(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    """Root mean square over `axis` (all of x by default)."""
    return np.sqrt(np.mean(np.square(x), axis=axis))


def metrics(scenario: Scenario, tr: dict, torque_cap: float | None = None) -> dict:
    """Success rate, max recoverable tilt / push, settling, tracking, effort, saturation.

    Saturation is the share of steps a wheel torque sits at `torque_cap` [N m], the controller's
    own cap (Controller.torque_cap), or at the motors' limit where it has none."""
    ok = ~tr["fallen"]
    dt, labels = tr["dt"], tr["labels"]
    torque = np.abs(tr["torque"])
    cap = tr["torque_limit"] if torque_cap is None else min(torque_cap, tr["torque_limit"])
    out = {
        "episodes": int(len(ok)),
        "success_rate": float(ok.mean()),
        "control_effort": float(
            (tr["torque"] ** 2).sum(axis=(0, 2)).mean() * dt
        ),  # integral of tau^2 [N^2 m^2 s]
        "peak_torque": float(torque.max()),
        "saturation_fraction": float((torque >= 0.99 * cap).any(axis=2).mean()),
    }
    if scenario.kind in ("tilt", "push"):
        by_label = {lab: ok[labels == lab].all() for lab in np.unique(labels)}
        passed = [lab for lab in sorted(by_label) if by_label[lab]]
        key = "max_recoverable_tilt_deg" if scenario.kind == "tilt" else "max_recovered_push_m_s"
        out[key] = float(max(passed)) if passed else 0.0
        out["success_by_label"] = {f"{lab:g}": float(ok[labels == lab].mean()) for lab in np.unique(labels)}
    if scenario.kind in ("tilt", "push", "standing") and ok.any():
        big = np.abs(np.nan_to_num(tr["pitch"][:, ok], nan=1.0)) > np.deg2rad(SETTLE_DEG)
        last = np.where(big.any(axis=0), big.shape[0] - np.argmax(big[::-1], axis=0), 0)
        out["settling_time_s"] = float(last.mean() * dt)
    if scenario.kind == "standing" and ok.any():
        xy = tr["xy"][:, ok]  # [T, episodes, 2]
        out["drift_m"] = float(np.linalg.norm(xy[-1] - xy[0], axis=-1).mean())
        # Drift alone misreads a rocking robot (the CPU policies swing 0.1-0.3 m at ~0.3 Hz): where a
        # swing ends after 30 s is chance. Sway is the rms distance from the episode's mean place.
        away = np.linalg.norm(xy - xy.mean(axis=0), axis=-1)
        out["sway_m"] = float(_rms(away, axis=0).mean())
        out["pitch_rms_deg"] = float(np.rad2deg(_rms(tr["pitch"][:, ok])))
    if scenario.kind == "robust" and ok.any():
        # drift: where the robot stands still after its start is caught, up to the kick (a COM offset
        # or a gyro bias shows as a slow roll); pitch RMS over the same stretch
        a, b = round(DRIFT_FROM_S / dt), round(ROBUST_KICK_S / dt)
        xy = tr["xy"][:, ok]
        out["drift_m"] = float(np.linalg.norm(xy[b] - xy[a], axis=-1).mean())
        out["pitch_rms_deg"] = float(np.rad2deg(_rms(tr["pitch"][a:b, ok])))
        cmd = tr["commands"][:, ok]
        step = round(ROBUST_STEP_S / dt)
        if np.abs(cmd[step:, :, 0]).max(initial=0.0) > 0:  # the drive controllers' speed step
            out["speed_rmse_m_s"] = float(_rms(tr["speed"][step:, ok] - cmd[step:, :, 0]))
    if scenario.kind in ("terrain", "tracking") and ok.any():
        # Roll against the lean at which gravity and the centrifugal force of the motion sum along
        # the body (left side up > 0, turning left > 0): -atan(v w / g); on a straight line, level.
        g = robot.gravity(robot.load_model())
        lean = -np.arctan(tr["speed"][:, ok] * tr["yaw_rate"][:, ok] / g)
        out["roll_rmse_deg"] = float(np.rad2deg(_rms(tr["roll"][:, ok] - lean)))
    if scenario.kind == "terrain" and ok.any():
        cmd = tr["commands"][:, ok]
        out["speed_rmse_m_s"] = float(_rms(tr["speed"][:, ok] - cmd[..., 0]))
    if scenario.kind == "tracking" and ok.any():
        cmd = tr["commands"][:, ok]
        err_v = tr["speed"][:, ok] - cmd[..., 0]
        err_w = tr["yaw_rate"][:, ok] - cmd[..., 1]
        out["speed_rmse_m_s"] = float(_rms(err_v))
        out["yaw_rate_rmse_rad_s"] = float(_rms(err_w))
        out["height_rmse_m"] = float(_rms(tr["leg"][:, ok] - cmd[..., 2]))
        top = np.abs(cmd[..., 0]).max()
        out["speed_overshoot"] = float(max(0.0, (tr["speed"][:, ok].max() - top) / top)) if top > 0 else 0.0
    return out


def _device(sim: str) -> str:
    """Where the episodes ran, for the report header (a full report is computed on the GPU)."""
    cpu = f"CPU ({os.cpu_count()} cores)"
    if sim == "mjx":
        import jax  # lazy: a C MuJoCo eval runs without jax

        dev = jax.devices()[0]
        return cpu if dev.platform == "cpu" else f"{dev.platform.upper()}: {dev.device_kind}"
    return cpu


def in_training_range(env: EnvConfig, mismatch: tuple[str, float] | None) -> bool:
    """Whether a training env config's randomization covers a robust scenario's plant mismatch."""
    if mismatch is None:
        return True
    draw, value = mismatch
    if draw == "latency":
        return value <= env.latency_substeps_max
    draw = "gyro_bias_x" if draw == "gyro_bias" else draw  # one bias on every axis
    if not env.randomize:
        return value == randomize.nominal_value(draw)
    lo, hi = randomize.value_range(env, draw)
    return lo - 1e-9 <= value <= hi + 1e-9


def _trained_on(ctrl: Controller) -> EnvConfig | None:
    """The env config a learned controller trained on (None: a classical one, or an exported file)."""
    env = getattr(ctrl, "env", None)
    return env if ctrl.kind != registry.LAW_KIND and isinstance(env, EnvConfig) else None


def _episodes(scenarios: list[Scenario]) -> int:
    return sum(len(s.episodes) for s in scenarios)


def _score(ctrl: Controller, scenarios: list[Scenario], sim: str, seed: int, plant: Plant) -> tuple:
    """One controller on every scenario: (traces, metrics per scenario, the torque cap [N m] its
    saturation counts from)."""
    t0, n_episodes = time.time(), _episodes(scenarios)

    def beat(t: int, steps: int) -> None:
        print(
            f"[eval] {ctrl.name}: step {t:,d}/{steps:,d} of {n_episodes} episodes, {time.time() - t0:.0f}s",
            flush=True,
        )

    traces = run_suite(scenarios, ctrl.act, sim, seed, ctrl.reset, beat, plant.env)
    cap = ctrl.torque_cap()
    results = {sc.name: metrics(sc, traces[sc.name], cap) for sc in scenarios}
    trained = _trained_on(ctrl)
    for sc in scenarios:
        if sc.kind == "robust" and trained is not None:
            results[sc.name]["in_training_range"] = in_training_range(trained, sc.mismatch)
    motors = traces[scenarios[0].name]["torque_limit"]
    return traces, results, round(motors if cap is None else min(cap, motors), 3)


def evaluate(
    controllers: list[Controller],
    suite_name: str,
    sim: str,
    episodes: int,
    out,
    video: bool = False,
    seed: int = 0,
    env_overrides: dict | None = None,
) -> dict:
    """Run every controller on the same episodes of a suite and write the side-by-side report.

    Args:
        controllers: Controllers (controllers.load), each run in turn; names must be distinct.
        suite_name: one of scenarios.suite_names(): a registered task's suite (balance, drive,
            terrain, ...), robust or all. It runs on its task's plant (scenarios.suite_task).
        sim: "mjx" (MJX, jit) or "mujoco" (C MuJoCo over a numpy batch).
        episodes: episodes per swept value of each scenario.
        out: the report directory, created if missing; existing files in it are replaced.
        video: also render one MP4 per controller (headless; MUJOCO_GL picks the GL backend).
        seed: draws the episodes (starts, pushes, commands, model draws, noise); the same seed
            gives every controller, and every later run, the same episodes.
        env_overrides: env config fields (validated: config.env_overrides) of the plant every
            scenario runs on (scenarios.suite_env); recorded in the report.

    Returns:
        results[controller][scenario] -> metrics (success_rate, settling_time_s, ...), as
        report.json holds them beside the run's meta.
    """
    out = Path(out)
    trained = [env.task for env in map(_trained_on, controllers) if env is not None]
    task = suite_task(suite_name, trained)
    plant = suite_env(env_overrides or {}, task.name)
    # the robust suite's speed step is for the controllers of a task that asks for one (drive's):
    # any of them gives it to every one
    speed_step = max((tasks.get(name).robust_speed_step for name in trained), default=0.0)
    scenarios = suite(suite_name, episodes, seed, plant, speed_step)
    results, traces, seconds, caps = {}, {}, {}, {}
    out.mkdir(parents=True, exist_ok=True)  # before the rollouts: C MuJoCo's warnings go in it
    with mujoco_warnings(out / MUJOCO_LOG) as warned, atomic.naming(out):  # a full disk: DiskFull names out
        for ctrl in controllers:
            t0 = time.time()
            traces[ctrl.name], results[ctrl.name], caps[ctrl.name] = _score(ctrl, scenarios, sim, seed, plant)
            seconds[ctrl.name] = round(time.time() - t0, 1)
            print(
                f"[eval] {ctrl.name}: {len(scenarios)} scenarios, {_episodes(scenarios)} episodes "
                f"in {seconds[ctrl.name]:.0f}s",
                flush=True,
            )
        meta = {
            "suite": suite_name,
            "task": task.name,  # whose plant and termination the episodes ran on
            "sim": sim,
            "device": _device(sim),
            "episodes": episodes,
            "seed": seed,
            "env": SUITE_OVERRIDES,
            "env_overrides": env_overrides or {},  # the user's plant (--env), on top of "env"
            "speed_step": speed_step > 0,  # the robust suite's speed step (Task.robust_speed_step)
            "controllers": {c.name: c.kind for c in controllers},
            "torque_caps": caps,  # N m each one's "time saturated" counts from
            "seconds": seconds,  # per controller, compiles included
        }
        report.plots(out, results, traces)  # first: report.md lists the plots it finds
        report.write(out, results, meta)
        if video:
            tilt = next((s for s in scenarios if s.kind == "tilt"), scenarios[0])
            hardest = max(tilt.episodes, key=lambda e: e.label * (e.label <= 20))
            for ctrl in controllers:
                ctrl.reset(1)
                report.video(out / f"{ctrl.name.replace('/', '_')}.mp4", ctrl.act, hardest, plant.env)
    if warned.count:
        print(
            f"[eval] C MuJoCo warned {warned.count} times (an unstable simulation): {warned.path}", flush=True
        )
    print(f"[eval] report: {out / 'report.md'}", flush=True)
    return results
