"""The eval report: report.json, report.md (controllers as columns), PNG plots, optional MP4s."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...envs.gym_env import TwoWheelGymEnv
from .rollout import heading_kick
from .scenarios import SUITE_ENV

# Rows of the side-by-side table: (metric key, label, format).
ROWS = (
    ("success_rate", "success rate", "{:.0%}"),
    ("in_training_range", "inside its training range", "{}"),
    ("max_recoverable_tilt_deg", "max recoverable tilt [deg]", "{:g}"),
    ("max_recovered_push_m_s", "max recovered push [m/s kick]", "{:g}"),
    ("settling_time_s", "settling time [s]", "{:.2f}"),
    ("drift_m", "drift [m]", "{:.3f}"),
    ("sway_m", "sway, rms about its mean place [m]", "{:.3f}"),
    ("pitch_rms_deg", "pitch RMS [deg]", "{:.2f}"),
    ("speed_rmse_m_s", "speed RMSE [m/s]", "{:.3f}"),
    ("yaw_rate_rmse_rad_s", "yaw-rate RMSE [rad/s]", "{:.3f}"),
    ("height_rmse_m", "height RMSE [m]", "{:.4f}"),
    ("roll_rmse_deg", "roll RMSE [deg] (against gravity and a turn's lean)", "{:.2f}"),
    ("speed_overshoot", "speed overshoot", "{:.0%}"),
    ("control_effort", "effort ∫τ² [N²m²s]", "{:.1f}"),
    ("peak_torque", "peak torque [N m]", "{:.2f}"),
    ("saturation_fraction", "time saturated", "{:.0%}"),
)

ROBUST_NOTE = (
    "Robust suite: each plant mismatch alone (`robust_<what>_<value>`: mass and motor strength as "
    "scales, COM shift [m] forward, latency [5 ms physics steps], noise as a multiple of the "
    "default, gyro bias [rad/s] on every axis, leg force as a scale), from +-10 deg starts, a "
    "0.5 m/s kick along the heading at 8 s; drift and pitch RMS from 2 s to the kick."
)
NONFINITE_NOTE = (
    "n/a: the value is not a finite number (NaN or infinite: the controller's actions or the "
    "simulation blew up); report.json holds null there and lists it under meta.nonfinite."
)
FAIRNESS = (
    "Every controller ran the same episodes (same starts, pushes, commands, model draws and sensor-noise "
    "seeds), in the same env config: same torque limits, control rate, observation noise and action "
    "latency. The LQR sees the observation a policy sees and acts through the same action interface."
)


def write(out: Path, results: dict, meta: dict) -> None:
    """results[controller][scenario] = metrics; traces go to the plots."""
    out.mkdir(parents=True, exist_ok=True)
    nonfinite: list[str] = []
    finite = _finite({"meta": meta, "results": results}, "", nonfinite)
    if nonfinite:
        finite["meta"]["nonfinite"] = [p.removeprefix("results/") for p in nonfinite]
    (out / "report.json").write_text(json.dumps(finite, indent=1, allow_nan=False))  # strict JSON
    names = list(results)
    scenarios = list(next(iter(results.values())))
    lines = [
        f"# Eval report ({meta['suite']} suite, {meta['sim']} on {meta.get('device', '?')}, "
        f"{meta['episodes']} episode{'' if meta['episodes'] == 1 else 's'} per setting)",
        "",
        FAIRNESS,
        "",
        "| scenario | metric | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for sc in scenarios:
        for key, label, fmt in ROWS:
            vals = [results[n][sc].get(key) for n in names]
            if all(v is None for v in vals):
                continue
            cells = [_cell(fmt, v) for v in vals]
            lines.append(f"| {sc} | {label} | " + " | ".join(cells) + " |")
    if nonfinite:
        lines += ["", NONFINITE_NOTE]
    if meta.get("torque_caps"):
        caps = ", ".join(f"{n} {c:.2f} N m" for n, c in meta["torque_caps"].items())
        lines += [
            "",
            f"Time saturated: the share of steps with a wheel torque at the controller's torque cap ({caps}; "
            "the motors' limit for a controller without a cap of its own).",
        ]
    if meta.get("env_overrides"):
        plant = ", ".join(f"`{k}={json.dumps(v)}`" for k, v in meta["env_overrides"].items())
        lines += ["", f"Plant (`--env`): {plant}."]
    if any(sc.startswith("robust_") for sc in scenarios):
        lines += ["", ROBUST_NOTE + (" With a speed step." if meta.get("speed_step") else "")]
    lines += ["", "Plots: " + ", ".join(f"`{p.name}`" for p in sorted(out.glob("*.png")))]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def _finite(value, path: str, found: list[str]):
    """`value` (dicts, lists, numbers) with every NaN or infinity as None, its path added to `found`."""
    if isinstance(value, dict):
        return {k: _finite(v, f"{path}/{k}".lstrip("/"), found) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v, f"{path}/{i}", found) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        found.append(path)
        return None
    return value


def _cell(fmt: str, value) -> str:
    """One table cell: '-' for a metric a controller does not have, n/a for a value that is not a
    finite number (NONFINITE_NOTE), yes / no for a flag."""
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "n/a"
    return ("yes" if value else "no") if isinstance(value, bool) else fmt.format(value)


def plots(out: Path, results: dict, traces: dict) -> None:
    """Success against tilt and push, tracking and terrain (roll) traces, one line per controller."""
    import matplotlib  # lazy: matplotlib loads where plots are drawn, not with every eval import

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    curves = [
        (sc, key)
        for sc in next(iter(results.values()))
        for key in ("success_by_label",)
        if key in results[names[0]][sc]
    ]
    if curves:
        fig, axes = plt.subplots(1, len(curves), figsize=(4.5 * len(curves), 3.5), squeeze=False)
        for ax, (sc, key) in zip(axes[0], curves):
            for n in names:
                by = results[n][sc][key]
                ax.plot([float(k) for k in by], list(by.values()), "o-", label=n)
            ax.set_title(_title(sc))
            ax.set_xlabel("initial tilt [deg]" if sc.startswith("tilt") else "push [m/s kick]")
            ax.set_ylabel("success rate")
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle("Success rate against the disturbance, per controller")
        fig.tight_layout()
        fig.savefig(out / "success.png", dpi=110)
        plt.close(fig)

    _robust_plot(plt, out, results)

    def tracking(ax, sc):
        first = traces[names[0]][sc]
        col, key, ylabel = (
            (1, "yaw_rate", "yaw rate [rad/s]")
            if "yaw" in sc
            else ((2, "leg", "leg [m]") if "height" in sc else (0, "speed", "speed [m/s]"))
        )
        t = np.arange(first[key].shape[0]) * first["dt"]
        ax.plot(t, first["commands"][:, 0, col], "k--", label="command")
        for n in names:
            ax.plot(t, traces[n][sc][key][:, 0], label=n)
        return ylabel

    def terrain(ax, sc):
        for n in names:
            roll = traces[n][sc]["roll"][:, 0]
            ax.plot(np.arange(roll.shape[0]) * traces[n][sc]["dt"], np.rad2deg(roll), label=n)
        return "roll [deg]"

    tracked = [sc for sc in traces[names[0]] if sc.startswith("track_")]
    _stacked(
        plt, out / "tracking.png", tracked, 2.4, tracking, "Command tracking (each scenario's first episode)"
    )
    on_terrain = [sc for sc in traces[names[0]] if sc.startswith("terrain_")]
    _stacked(
        plt, out / "terrain.png", on_terrain, 2.0, terrain, "Roll on terrain (each scenario's first episode)"
    )


def _robust_plot(plt, out: Path, results: dict) -> None:
    """robust.png: success against the mismatch's size, a panel per kind of mismatch."""
    first = next(iter(results.values()))
    levels: dict[str, list[tuple[float, str]]] = {}
    for sc in first:
        if sc.startswith("robust_") and sc != "robust_nominal":
            what, _, value = sc.removeprefix("robust_").rpartition("_")
            levels.setdefault(what, []).append((float(value), sc))
    if not levels:
        return
    fig, axes = plt.subplots(1, len(levels), figsize=(2.6 * len(levels), 3.0), squeeze=False)
    for ax, (what, points) in zip(axes[0], levels.items()):
        points.sort()
        for name, res in results.items():
            nominal = res.get("robust_nominal", {}).get("success_rate")
            xs = [x for x, _ in points]
            ys = [res[sc]["success_rate"] for _, sc in points]
            ax.plot(xs, ys, "o-", label=name)
            if nominal is not None:
                ax.axhline(nominal, color=ax.lines[-1].get_color(), lw=0.6, ls=":")
        ax.set_title(what.replace("_", " "))
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("success rate")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Success against plant mismatch (dotted: the nominal plant)")
    fig.tight_layout()
    fig.savefig(out / "robust.png", dpi=110)
    plt.close(fig)


def _title(scenario: str) -> str:
    """A scenario id as a panel title: `track_speed_step` -> `speed step`."""
    for prefix in ("track_", "terrain_", "robust_"):
        scenario = scenario.removeprefix(prefix)
    return scenario.replace("_", " ")


def _stacked(plt, path: Path, scenarios: list[str], height: float, draw, title: str) -> None:
    """One time-trace panel per scenario, stacked; draw(ax, scenario) plots it and returns its y label."""
    if not scenarios:
        return
    fig, axes = plt.subplots(len(scenarios), 1, figsize=(8, height * len(scenarios) + 0.5), squeeze=False)
    for ax, sc in zip(axes[:, 0], scenarios):
        ax.set_ylabel(draw(ax, sc))
        ax.set_title(_title(sc))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def video(path: Path, controller, episode, env_cfg=SUITE_ENV, seconds: float = 5.0) -> None:
    """An MP4 of one episode in C MuJoCo, rendered headless (MUJOCO_GL=egl by default)."""
    import imageio  # lazy: the video writer and renderer load for --video only

    env = TwoWheelGymEnv(env_cfg, render_mode="rgb_array")
    obs, _ = env.reset(
        seed=0, options={"start": episode.start, "model": episode.model_u, "command": episode.commands[0]}
    )
    frames = []
    for t in range(round(seconds / env.cfg.ctrl_dt)):
        if episode.push_step == t:
            env.data.qvel[:2] += heading_kick(np, env.data.qpos, np.asarray(episode.push))
        obs, _, done, _, _ = env.step(controller(obs[None])[0])
        frames.append(env.render())
        if done:
            break
    env.close()
    imageio.mimwrite(path, frames, fps=round(1 / env.cfg.ctrl_dt), macro_block_size=None)
