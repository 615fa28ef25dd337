"""The scenario suite: every controller meets the same episodes, seeds and noise, in MJX or C MuJoCo.

A scenario is a list of episodes, each fixed by its start (task.reset_state's uniforms), its model
draw (randomize's uniforms over the scenario's ranges), a command schedule [T, 3] and an optional
push (a velocity kick to the base at one step). Both simulators take the same episodes through
`reset_with` / `reset(options=...)`, so the comparison is exact: same torque limits, control rate,
sensor noise and latency for the LQR and every policy (the env config is the scenario's, not the
controller's).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Callable

import numpy as np

from twowheel import envs
from twowheel.envs import randomize, task

Controller = Callable[[np.ndarray], np.ndarray]  # obs [B, OBS_SIZE] -> action [B, 4]
Reset = Callable[[int], None]  # batch size -> None: a controller's episodes start

# One env config for the whole suite, so it compiles once: default sensor noise; no random pushes
# (scenarios push on purpose); randomization ranges wide enough for every robustness variant, each
# episode picking its point in them (NEUTRAL = the nominal robot); commands as given (tracking).
SUITE_ENV = {
    "push_interval_s": 0.0,
    "randomize": True,
    "mass_scale": 0.3,
    "com_shift": 0.02,
    "friction": [0.3, 1.2],
    "motor_strength": [1.0, 1.0],
    "leg_stiffness": [1.0, 1.0],
    "latency_substeps_max": 2,
    "init_pitch_deg": 45.0,
    "init_pitch_rate": 2.0,
    "init_speed": 0.0,
    "init_yaw_rate": 0.0,
    "command_speed": 1.0,
    "command_yaw_rate": 1.5,
    "slope_deg": 15.0,  # terrain scenarios pick their slope and bumps; the others keep them off
    "bumps": 4,
    "bump_height": 0.04,
    "bump_spacing": 1.5,
}
# nominal mass, COM, friction 1.0; flat (slope 0) and no bumps (height 0)
NEUTRAL = np.array([0.5, 0.5, 0.5, (1.0 - 0.3) / 0.9, 0.5, 0.5, 0.0, 0.0, 0.0, 0.5, 0.0])
SETTLE_DEG = 2.0  # settled once |pitch| stays below this


@dataclasses.dataclass
class Episode:
    label: float  # the swept value: tilt [deg], push [m/s], ...
    start: np.ndarray  # [RESET_UNIFORMS]
    model_u: np.ndarray  # [randomize.UNIFORMS]
    commands: np.ndarray  # [T, 3] speed, yaw rate, leg height
    push_step: int = -1
    push: tuple[float, float] = (0.0, 0.0)


@dataclasses.dataclass
class Scenario:
    name: str
    kind: str  # tilt | push | tracking | robustness | standing | terrain
    episodes: list[Episode]


def _start(pitch_deg=0.0, pitch_rate=0.0, leg=0.08, seed_u=0.5) -> np.ndarray:
    """Uniforms of task.reset_state for a start at this pitch (init_pitch_deg = 45) and leg."""
    lo, hi = envs.default_config("balance")["leg_range"]
    return np.array(
        [(pitch_deg / 45 + 1) / 2, (pitch_rate / 2 + 1) / 2, 0.5, seed_u, 0.5, (leg - lo) / (hi - lo), 0.0]
    )


def suite(name: str, episodes: int, seed: int = 0) -> list[Scenario]:
    """The scenarios of `name` (balance | drive | all), `episodes` per swept value."""
    rng = np.random.default_rng(seed)
    neutral = NEUTRAL
    leg = 0.08

    def hold(seconds, cmd=(0.0, 0.0, leg)):
        return np.tile(np.array(cmd, dtype=float), (round(seconds / 0.02), 1))

    def eps(label, n, **kw):
        return [
            Episode(
                label,
                start=kw.pop("start", _start(leg=leg, seed_u=rng.uniform())),
                model_u=kw.pop("model_u", neutral),
                **kw,
            )
            for _ in range(n)
        ]

    out: list[Scenario] = []
    if name in ("balance", "all"):
        tilt = []
        for deg in range(5, 45, 5):
            for i in range(episodes):
                rate = rng.uniform(-0.5, 0.5)
                tilt += eps(
                    deg,
                    1,
                    start=_start(deg * (1 if i % 2 == 0 else -1), rate, leg, rng.uniform()),
                    commands=hold(5),
                )
        out.append(Scenario("tilt_recovery", "tilt", tilt))
        for direction, axis in (("forward", (1.0, 0.0)), ("sideways", (0.0, 1.0))):
            push = []
            for speed in (0.25, 0.5, 0.75, 1.0, 1.25, 1.5):
                push += eps(
                    speed, episodes, commands=hold(5), push_step=50, push=(speed * axis[0], speed * axis[1])
                )
            out.append(Scenario(f"push_{direction}", "push", push))
        # (name, index into the model uniforms, value): the ends of SUITE_ENV's ranges
        variants = [
            ("mass_-30%", 0, 0.0),
            ("mass_+30%", 0, 1.0),
            ("com_+2cm", 1, 1.0),
            ("com_-2cm", 1, 0.0),
            ("friction_0.3", 3, 0.0),
            ("friction_1.2", 3, 1.0),
        ]
        for label, index, u in variants:
            model_u = neutral.copy()
            model_u[index] = u
            out.append(
                Scenario(
                    f"robust_{label}",
                    "robustness",
                    eps(10.0, episodes, start=_start(10.0, 0.0, leg, 0.5), model_u=model_u, commands=hold(5)),
                )
            )
        late = _start(10.0, 0.0, leg, 0.5)
        late[6] = 0.99  # the latency uniform: 2 physics steps (10 ms) late
        out.append(
            Scenario("robust_latency_10ms", "robustness", eps(10.0, episodes, start=late, commands=hold(5)))
        )
        out.append(Scenario("standing_30s", "standing", eps(0.0, episodes, commands=hold(30))))
    if name in ("drive", "all"):
        out += _tracking(episodes, rng, leg, neutral)
    if name in ("terrain", "all"):
        out += _terrain(episodes, rng, leg, neutral)
    return out


def _terrain(episodes: int, rng, leg: float, neutral: np.ndarray) -> list[Scenario]:
    """Side slope, ramp up and down, a washboard of bumps: driving forward at `speed` over 8 s.

    Slopes and bumps are laid out relative to each episode's random heading (start uniform 3).
    """
    t = np.arange(round(8 / 0.02)) * 0.02
    out = []
    for name, speed, slope, downhill, bump in [
        ("side_slope_10deg", 0.3, 10.0, 0.5, 0.0),  # downhill to the left of the heading
        ("side_slope_15deg", 0.3, 15.0, -0.5, 0.0),  # ... to the right
        ("ramp_up_10deg", 0.3, 10.0, 1.0, 0.0),
        ("ramp_down_10deg", 0.3, 10.0, 0.0, 0.0),
        ("bumps_2cm", 0.5, 0.0, 0.0, 0.02),
        ("bumps_4cm", 0.5, 0.0, 0.0, 0.04),
    ]:
        cmd = np.stack([np.clip(t - 0.5, 0, 1) * speed, 0 * t, leg + 0 * t], 1)  # speed ramps up in 1 s
        eps = []
        for _ in range(episodes):
            start = _start(0.0, 0.0, leg, rng.uniform())
            heading = np.pi * (2 * start[3] - 1)  # task.reset_state's yaw
            model_u = neutral.copy()
            model_u[6] = slope / SUITE_ENV["slope_deg"]
            model_u[7] = ((heading + np.pi * downhill) / (2 * np.pi)) % 1.0
            model_u[8] = (heading / (2 * np.pi)) % 1.0  # the bumps follow each other along the heading
            model_u[10] = bump / SUITE_ENV["bump_height"]
            eps.append(Episode(slope or bump * 100, start, model_u, cmd))
        out.append(Scenario(f"terrain_{name}", "terrain", eps))
    return out


def _tracking(episodes: int, rng, leg: float, neutral: np.ndarray) -> list[Scenario]:
    t = np.arange(round(10 / 0.02)) * 0.02
    lo, hi = envs.default_config("drive")["leg_range"]
    profiles = {
        "speed_step": np.stack([np.where(t > 1, 0.5, 0.0), 0 * t, leg + 0 * t], 1),
        "speed_ramp": np.stack([np.clip((t - 1) / 4, 0, 1) * 1.0, 0 * t, leg + 0 * t], 1),
        "yaw_rate_step": np.stack([0 * t, np.where(t > 1, 1.0, 0.0), leg + 0 * t], 1),
        "height_change": np.stack(
            [np.where(t > 1, 0.3, 0.0), 0 * t, np.where(t > 3, hi, np.where(t > 1, lo, leg))], 1
        ),
    }
    return [
        Scenario(
            f"track_{name}",
            "tracking",
            [Episode(0.0, _start(0.0, 0.0, leg, rng.uniform()), neutral, cmd) for _ in range(episodes)],
        )
        for name, cmd in profiles.items()
    ]


@functools.cache
def _mjx_fns(env_json: str):
    """(env, jit(vmap(reset_with)), jit(vmap(step))) for one env config, built once per process.

    Cached so that every controller of an eval, and every checkpoint of a parity benchmark, reuses
    one compiled step (jit caches by function identity: a fresh closure per batch would re-trace).
    """
    import jax

    env = envs.make("balance", **json.loads(env_json))

    def one(state, action, command, kick):
        """One env step with the scenario's command and push applied first."""
        info = {**state.info, "command": command}
        data = state.pipeline_state.replace(qvel=state.pipeline_state.qvel.at[:2].add(kick))
        return env.step(state.replace(info=info, pipeline_state=data), action)

    return env, jax.jit(jax.vmap(env.reset_with)), jax.jit(jax.vmap(one))


class MJXSim:
    """A batch of episodes on the MJX env; one jitted vmapped step per control step."""

    def __init__(self, env_cfg: dict, episodes: list[Episode], seed: int):
        import jax
        import jax.numpy as jnp

        self.jnp = jnp
        _, reset, self._step = _mjx_fns(json.dumps(env_cfg, sort_keys=True))
        keys = jax.random.split(jax.random.PRNGKey(seed), len(episodes))
        self.state = reset(
            keys,
            jnp.asarray(np.stack([e.start for e in episodes]), jnp.float32),
            jnp.asarray(np.stack([e.model_u for e in episodes]), jnp.float32),
            jnp.asarray(np.stack([e.commands[0] for e in episodes]), jnp.float32),
        )

    def obs(self) -> np.ndarray:
        return np.asarray(self.state.obs)

    def step(self, action: np.ndarray, command: np.ndarray, kick: np.ndarray):
        jnp = self.jnp
        self.state = self._step(
            self.state,
            jnp.asarray(action, jnp.float32),
            jnp.asarray(command, jnp.float32),
            jnp.asarray(kick, jnp.float32),
        )
        d = self.state.pipeline_state
        return np.asarray(d.qpos), np.asarray(d.qvel), np.asarray(self.state.done)


class MujocoSim:
    """The same batch on C MuJoCo: one envs.cpu_batch.CpuBatch, episode i seeded with seed + i."""

    def __init__(self, env_cfg: dict, episodes: list[Episode], seed: int):
        from twowheel.envs.cpu_batch import CpuBatch

        self.batch = CpuBatch(env_cfg, len(episodes))
        self.batch.rngs = [np.random.default_rng(seed + i) for i in range(len(episodes))]
        options = [{"start": e.start, "model": e.model_u, "command": e.commands[0]} for e in episodes]
        self._obs = self.batch.reset(range(len(episodes)), options)
        self._done = np.zeros(len(episodes), bool)
        b = self.batch
        self._frozen = b.qpos.copy(), b.qvel.copy()

    def obs(self) -> np.ndarray:
        return self._obs

    def step(self, action, command, kick):
        b = self.batch
        b.command[:] = command
        for i in np.flatnonzero(np.any(kick != 0, axis=1)):
            b.datas[i].qvel[:2] += kick[i]
        obs, _, done, _ = b.step(action)
        # A fallen robot stays where it fell: its rows keep the state of the step it fell on.
        live = ~self._done
        self._obs[live] = obs[live]
        for frozen, now in zip(self._frozen, (b.qpos, b.qvel)):
            frozen[live] = now[live]
        self._done |= done
        return *(x.copy() for x in self._frozen), self._done.astype(np.float32)


def run_suite(
    scenarios: list[Scenario], controller: Controller, sim: str, seed: int, reset: Reset | None = None
) -> dict[str, dict]:
    """Roll every episode of every scenario as ONE batch (one compile); traces [T, B] per scenario.

    `reset(B)` starts the controller's episodes (a controller with state: the LQR's estimator).
    Shorter episodes hold their last command until the longest ends; their traces are cut back.
    """
    env_cfg = envs.resolve_config("balance", SUITE_ENV)
    eps = [e for sc in scenarios for e in sc.episodes]
    if reset is not None:
        reset(len(eps))
    batch = (MJXSim if sim == "mjx" else MujocoSim)(env_cfg, eps, seed)
    spec = task.TaskSpec.build(env_cfg, envs.robot.load_model())
    steps = max(len(e.commands) for e in eps)
    commands = np.stack(
        [np.concatenate([e.commands, np.repeat(e.commands[-1:], steps - len(e.commands), 0)]) for e in eps],
        axis=1,
    )  # [T, B, 3]
    fallen = np.zeros((steps, len(eps)), bool)
    down = np.stack([randomize.down(np, env_cfg, e.model_u) for e in eps])  # [B, 3]
    trace = {k: [] for k in ("pitch", "roll", "speed", "yaw_rate", "xy", "leg", "torque")}
    for t in range(steps):
        kick = np.array([e.push if e.push_step == t else (0.0, 0.0) for e in eps])
        action = np.asarray(controller(batch.obs()), dtype=np.float64)
        qpos, qvel, done = batch.step(action, commands[t], kick)
        fallen[t] = (done > 0) | (fallen[t - 1] if t else False)
        reading = task.read(np, spec, qpos, qvel, down)  # one pass over the quaternions, as the envs
        trace["pitch"].append(np.where(fallen[t], np.nan, reading.pitch))
        trace["roll"].append(np.where(fallen[t], np.nan, reading.roll))
        trace["speed"].append(task.ground_speed(np, spec, reading, qpos, qvel))  # the truth, not the encoders
        trace["yaw_rate"].append(qvel[:, 5])
        trace["xy"].append(qpos[:, :2])  # the base over the floor: drift is the truth, not the encoders
        trace["leg"].append(qpos[:, spec.layout.leg_qpos].mean(axis=1))
        trace["torque"].append(np.clip(action[:, :2], -1, 1) * spec.torque_limit)
    full = {k: np.stack(v) for k, v in trace.items()}
    out, i = {}, 0
    for sc in scenarios:
        n, length = len(sc.episodes), len(sc.episodes[0].commands)
        cut = {k: v[:length, i : i + n] for k, v in full.items()}
        cut.update(
            fallen=fallen[length - 1, i : i + n],
            labels=np.array([e.label for e in sc.episodes]),
            commands=commands[:length, i : i + n],
            torque_limit=spec.torque_limit,
            dt=env_cfg["ctrl_dt"],
        )
        out[sc.name] = cut
        i += n
    return out


def _rms(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    """Root mean square over `axis` (all of x by default)."""
    return np.sqrt(np.mean(np.square(x), axis=axis))


def metrics(scenario: Scenario, tr: dict) -> dict:
    """Success rate, max recoverable tilt / push, settling, tracking, effort, saturation."""
    ok = ~tr["fallen"]
    dt, labels = tr["dt"], tr["labels"]
    torque = np.abs(tr["torque"])
    out = {
        "episodes": int(len(ok)),
        "success_rate": float(ok.mean()),
        "control_effort": float(
            (tr["torque"] ** 2).sum(axis=(0, 2)).mean() * dt
        ),  # integral of tau^2 [N^2 m^2 s]
        "peak_torque": float(torque.max()),
        "saturation_fraction": float((torque >= 0.99 * tr["torque_limit"]).any(axis=2).mean()),
    }
    if scenario.kind in ("tilt", "push"):
        by_label = {lab: ok[labels == lab].all() for lab in np.unique(labels)}
        passed = [lab for lab in sorted(by_label) if by_label[lab]]
        key = "max_recoverable_tilt_deg" if scenario.kind == "tilt" else "max_recovered_push_m_s"
        out[key] = float(max(passed)) if passed else 0.0
        out["success_by_label"] = {f"{lab:g}": float(ok[labels == lab].mean()) for lab in np.unique(labels)}
    if scenario.kind in ("tilt", "push", "robustness", "standing") and ok.any():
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
    if scenario.kind == "terrain" and ok.any():
        cmd = tr["commands"][:, ok]
        out["roll_rmse_deg"] = float(np.rad2deg(_rms(tr["roll"][:, ok])))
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
    import os

    cpu = f"CPU ({os.cpu_count()} cores)"
    if sim == "mjx":
        import jax

        dev = jax.devices()[0]
        return cpu if dev.platform == "cpu" else f"{dev.platform.upper()}: {dev.device_kind}"
    return cpu


def evaluate(
    controllers: list, suite_name: str, sim: str, episodes: int, out, video: bool = False, seed: int = 0
) -> dict:
    """Run every controller on the same suite; write report.json, report.md, plots (and MP4s)."""
    import time
    from pathlib import Path

    from twowheel.train import report

    out = Path(out)
    scenarios = suite(suite_name, episodes, seed)
    results, traces, seconds = {}, {}, {}
    for ctrl in controllers:
        t0 = time.time()
        traces[ctrl.name] = run_suite(scenarios, ctrl.act, sim, seed, ctrl.reset)
        results[ctrl.name] = {sc.name: metrics(sc, traces[ctrl.name][sc.name]) for sc in scenarios}
        seconds[ctrl.name] = round(time.time() - t0, 1)
        print(
            f"[eval] {ctrl.name}: {len(scenarios)} scenarios, "
            f"{sum(len(s.episodes) for s in scenarios)} episodes in {seconds[ctrl.name]:.0f}s",
            flush=True,
        )
    meta = {
        "suite": suite_name,
        "sim": sim,
        "device": _device(sim),
        "episodes": episodes,
        "seed": seed,
        "env": SUITE_ENV,
        "controllers": {c.name: c.kind for c in controllers},
        "seconds": seconds,  # per controller, compiles included
    }
    out.mkdir(parents=True, exist_ok=True)
    report.plots(out, results, traces)  # first: report.md lists the plots it finds
    report.write(out, results, meta)
    if video:
        tilt = next((s for s in scenarios if s.kind == "tilt"), scenarios[0])
        hardest = max(tilt.episodes, key=lambda e: e.label * (e.label <= 20))
        for ctrl in controllers:
            ctrl.reset(1)
            report.video(out / f"{ctrl.name.replace('/', '_')}.mp4", ctrl.act, hardest)
    print(f"[eval] report: {out / 'report.md'}", flush=True)
    return results
