"""The scenario suite: every controller meets the same episodes, seeds and noise.

A scenario is a list of episodes, each fixed by its start (task.reset_state's uniforms), its model
draw (randomize's uniforms over the scenario's ranges), a command schedule [T, 3] and an optional
push (a velocity kick to the base at one step). Both simulators take the same episodes through
`reset_with` / `reset(options=...)` (train/eval/rollout.py), so the comparison is exact: same torque
limits, control rate, sensor noise and latency for the LQR and every policy (the env config is the
scenario's, not the controller's).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ... import envs
from ...envs import randomize

# One env config for the whole suite, so it compiles once: default sensor noise; no random pushes
# (scenarios push on purpose); randomization ranges wide enough for every plant the suites run,
# each episode picking its point in them (randomize.uniforms of the values it names); commands as
# given (tracking). SUITE_OVERRIDES is what the suite changes in balance's defaults (reports show
# it), SUITE_ENV the config every rollout of the suite runs (suite_env: with a user's plant).
SUITE_OVERRIDES = {
    "push_interval_s": 0.0,
    "randomize": True,
    "mass_scale": 0.3,
    "com_shift": 0.04,
    "friction": [0.3, 1.2],
    "motor_strength": [0.6, 1.0],
    "leg_stiffness": [1.0, 1.0],
    "leg_force": [0.5, 1.0],
    "obs_noise_scale": [1.0, 3.0],
    "gyro_bias": 0.1,
    "latency_substeps_max": 8,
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
SUITE_ENV = envs.resolve_config("balance", SUITE_OVERRIDES)
# The robust suite's plant mismatches, each alone: (draw, values); the first values lie at the
# edge of the GPU configs' training ranges, the others up to about twice beyond. "latency" is in
# physics steps (5 ms), past one control period (4) as a delay line.
ROBUST = (
    ("mass", (0.7, 1.3)),
    ("com_x", (0.02, 0.04)),
    ("friction", (0.7, 0.5, 0.35)),
    ("motor_strength", (0.85, 0.7, 0.6)),
    ("latency", (2, 4, 8)),
    ("noise_scale", (2.0, 3.0)),
    ("gyro_bias", (0.05, 0.1)),
    ("leg_force", (0.5,)),
)
ROBUST_TILT_DEG = 10.0  # each case starts at +-this, alternating
ROBUST_KICK_M_S = 0.5  # along the heading, at ROBUST_KICK_S
ROBUST_KICK_S, ROBUST_STEP_S, ROBUST_S = 8.0, 10.0, 14.0  # kick; speed step (drive); episode end
ROBUST_STEP_M_S = 0.5
DRIFT_FROM_S = 2.0  # drift is measured from here (the start's tilt caught) to the kick


@dataclasses.dataclass
class Episode:
    label: float  # the swept value: tilt [deg], push [m/s], ...
    start: np.ndarray  # [RESET_UNIFORMS]
    model_u: np.ndarray  # [randomize.UNIFORMS]
    commands: np.ndarray  # [T, 3] speed, yaw rate, leg height
    push_step: int = -1
    push: tuple[float, float] = (0.0, 0.0)  # forward (along the heading), sideways (along the axle) [m/s]


@dataclasses.dataclass
class Scenario:
    name: str
    kind: str  # tilt | push | tracking | robust | standing | terrain
    episodes: list[Episode]
    # robust: the plant mismatch (draw, value) this scenario runs; None for the nominal plant
    mismatch: tuple[str, float] | None = None


@dataclasses.dataclass(frozen=True)
class Plant:
    """The robot the suite runs: the suite's env config, the values of its nominal episodes."""

    env: envs.EnvConfig
    values: dict  # randomize draw -> value of the nominal robot (MJCF nominal unless --env says)
    latency: int  # physics steps of actuation latency of every episode (0 unless --env says)

    def model_u(self, **mismatch: float) -> np.ndarray:
        """[randomize.UNIFORMS] the draw of this plant with `mismatch` (draw -> value) on top."""
        values = dict(self.values)
        for draw, value in mismatch.items():
            if draw == "gyro_bias":  # one bias on every axis
                values.update({f"gyro_bias_{a}": value for a in "xyz"})
            else:
                values[draw] = value
        return randomize.uniforms(self.env, values)

    def latency_u(self, steps: int | None = None) -> float:
        """task.reset_state's latency uniform for `steps` physics steps (default: the plant's)."""
        steps = self.latency if steps is None else steps
        return (steps + 0.5) / (self.env.latency_substeps_max + 1)


NOMINAL = Plant(SUITE_ENV, {}, 0)


def suite_env(user: dict) -> Plant:
    """The plant of a user's env overrides (`--env`, already validated): SUITE_ENV with them.

    A randomization range the user sets is their robot: its midpoint is the nominal episodes'
    value, and the suite's range widens to cover it; `latency_substeps_max` is their latency.
    Every other field is set as given (sensor noise, control period, fall angle, ...).
    """
    merged = SUITE_ENV.to_dict()
    for key, value in user.items():  # groups (obs_noise, reward_scales) merge key by key
        merged[key] = {**merged[key], **value} if isinstance(value, dict) else value
    values = {}
    for draw, key in randomize.RANGE_KEY.items():
        if key not in user:
            continue
        lo, hi = randomize.value_range(envs.resolve_config("balance", {key: user[key]}), draw)
        values[draw] = (lo + hi) / 2
        suite_lo, suite_hi = randomize.value_range(SUITE_ENV, draw)
        if isinstance(user[key], list):
            merged[key] = [min(lo, suite_lo), max(hi, suite_hi)]
        else:  # a symmetric spread: mass_scale, com_shift, gyro_bias
            merged[key] = max(user[key], getattr(SUITE_ENV, key))
    latency = int(user.get("latency_substeps_max", 0))
    merged["latency_substeps_max"] = max(latency, SUITE_ENV.latency_substeps_max)
    return Plant(envs.resolve_config("balance", merged), values, latency)


def _start(pitch_deg=0.0, pitch_rate=0.0, leg=0.08, seed_u=0.5, latency_u=0.0) -> np.ndarray:
    """Uniforms of task.reset_state for a start at this pitch (init_pitch_deg = 45) and leg."""
    lo, hi = envs.default_config("balance").leg_range
    return np.array(
        [
            (pitch_deg / 45 + 1) / 2,
            (pitch_rate / 2 + 1) / 2,
            0.5,
            seed_u,
            0.5,
            (leg - lo) / (hi - lo),
            latency_u,
        ]
    )


SUITES = ("balance", "drive", "terrain", "robust", "all")


def suite(
    name: str, episodes: int, seed: int = 0, plant: Plant = NOMINAL, drive: bool = False
) -> list[Scenario]:
    """The scenarios of `name` (SUITES; `all` is every other one), `episodes` per swept value.

    `plant` is the robot they run on (suite_env); `drive` gives the robust suite's episodes a
    speed step after the kick (for drive controllers).
    """
    rng = np.random.default_rng(seed)
    # Scenarios added to a suite draw from a stream of their own, so every earlier scenario keeps
    # its episodes and earlier reports stay comparable with new ones.
    later = np.random.default_rng([seed, 1])
    neutral = plant.model_u()
    leg = 0.08
    late = plant.latency_u()

    def hold(seconds, cmd=(0.0, 0.0, leg)):
        return np.tile(np.array(cmd, dtype=float), (round(seconds / 0.02), 1))

    def eps(label, n, **kw):
        return [
            Episode(
                label,
                start=kw.pop("start", _start(leg=leg, seed_u=rng.uniform(), latency_u=late)),
                model_u=kw.pop("model_u", neutral),
                **kw,
            )
            for _ in range(n)
        ]

    out: list[Scenario] = []
    if name in ("balance", "all"):
        # The sweeps run to their ends so that their maxima tell controllers apart: tilts to 45 deg
        # (the last step below the 50 deg fall limit), kicks to 2 m/s (where every controller falls).
        tilt = []
        for deg in range(5, 50, 5):
            for i in range(episodes):
                rate = rng.uniform(-0.5, 0.5)
                tilt += eps(
                    deg,
                    1,
                    start=_start(deg * (1 if i % 2 == 0 else -1), rate, leg, rng.uniform(), late),
                    commands=hold(5),
                )
        out.append(Scenario("tilt_recovery", "tilt", tilt))
        for direction, axis in (("forward", (1.0, 0.0)), ("sideways", (0.0, 1.0))):
            push = []
            for speed in np.arange(1, 9) * 0.25:
                push += eps(
                    speed, episodes, commands=hold(5), push_step=50, push=(speed * axis[0], speed * axis[1])
                )
            out.append(Scenario(f"push_{direction}", "push", push))
        out.append(Scenario("standing_30s", "standing", eps(0.0, episodes, commands=hold(30))))
    if name in ("drive", "all"):
        out += _tracking(episodes, rng, later, leg, neutral, late)
    if name in ("terrain", "all"):
        out += _terrain(episodes, rng, later, leg, neutral, late)
    if name in ("robust", "all"):
        out += _robust(episodes, np.random.default_rng([seed, 2]), leg, plant, drive)
    return out


def _robust(episodes: int, rng, leg: float, plant: Plant, drive: bool) -> list[Scenario]:
    """Each plant mismatch alone: +-10 deg starts, standing, a kick along the heading (and a speed step)."""
    t = np.arange(round(ROBUST_S / 0.02)) * 0.02
    speed = np.where((t >= ROBUST_STEP_S) & drive, ROBUST_STEP_M_S, 0.0)
    commands = np.stack([speed, 0 * t, leg + 0 * t], 1)
    kick = round(ROBUST_KICK_S / 0.02)
    cases = [("nominal", None)] + [(draw, v) for draw, values in ROBUST for v in values]
    out = []
    for draw, value in cases:
        model_u = plant.model_u() if draw in ("nominal", "latency") else plant.model_u(**{draw: value})
        late = plant.latency_u(value if draw == "latency" else None)
        eps = []
        for i in range(episodes):
            tilt = ROBUST_TILT_DEG * (1 if i % 2 == 0 else -1)
            start = _start(tilt, 0.0, leg, rng.uniform(), late)
            eps.append(Episode(tilt, start, model_u, commands, kick, (ROBUST_KICK_M_S, 0.0)))
        name = "robust_nominal" if value is None else f"robust_{draw}_{value:g}"
        out.append(Scenario(name, "robust", eps, None if value is None else (draw, float(value))))
    return out


def _terrain(episodes: int, rng, later, leg: float, neutral: np.ndarray, late: float) -> list[Scenario]:
    """Side slope, ramp up and down, a washboard of bumps: driving forward at `speed` over 8 s.

    Slopes and bumps are laid out relative to each episode's random heading (start uniform 3).
    """
    t = np.arange(round(8 / 0.02)) * 0.02
    out = []
    for name, speed, turn, slope, downhill, bump in [
        ("side_slope_10deg", 0.3, 0.0, 10.0, 0.5, 0.0),  # downhill to the left of the heading
        ("side_slope_15deg", 0.3, 0.0, 15.0, -0.5, 0.0),  # ... to the right
        ("ramp_up_10deg", 0.3, 0.0, 10.0, 1.0, 0.0),
        ("ramp_down_10deg", 0.3, 0.0, 10.0, 0.0, 0.0),
        ("bumps_2cm", 0.5, 0.0, 0.0, 0.0, 0.02),
        ("bumps_4cm", 0.5, 0.0, 0.0, 0.0, 0.04),
        # circles on a slope: the slope turns under the robot, once every 6.3 s
        ("turn_on_slope_10deg", 0.5, 1.0, 10.0, 0.5, 0.0),
    ]:
        # speed ramps up in 1 s; a turn starts at 2 s
        cmd = np.stack([np.clip(t - 0.5, 0, 1) * speed, np.where(t > 2, turn, 0.0), leg + 0 * t], 1)
        eps = []
        draw = later if turn else rng
        for _ in range(episodes):
            start = _start(0.0, 0.0, leg, draw.uniform(), late)
            heading = np.pi * (2 * start[3] - 1)  # task.reset_state's yaw
            model_u = neutral.copy()
            k = (
                randomize.ROBOT_UNIFORMS
            )  # terrain.UNIFORMS: slope, its direction, bump heading, phase, height
            model_u[k] = slope / SUITE_ENV.slope_deg
            model_u[k + 1] = ((heading + np.pi * downhill) / (2 * np.pi)) % 1.0
            model_u[k + 2] = (heading / (2 * np.pi)) % 1.0  # the bumps follow each other along the heading
            model_u[k + 4] = bump / SUITE_ENV.bump_height
            eps.append(Episode(slope or bump * 100, start, model_u, cmd))
        out.append(Scenario(f"terrain_{name}", "terrain", eps))
    return out


def _tracking(episodes: int, rng, later, leg: float, neutral: np.ndarray, late: float) -> list[Scenario]:
    t = np.arange(round(10 / 0.02)) * 0.02
    lo, hi = envs.default_config("drive").leg_range
    profiles = {
        "speed_step": np.stack([np.where(t > 1, 0.5, 0.0), 0 * t, leg + 0 * t], 1),
        "speed_ramp": np.stack([np.clip((t - 1) / 4, 0, 1) * 1.0, 0 * t, leg + 0 * t], 1),
        "yaw_rate_step": np.stack([0 * t, np.where(t > 1, 1.0, 0.0), leg + 0 * t], 1),
        "height_change": np.stack(
            [np.where(t > 1, 0.3, 0.0), 0 * t, np.where(t > 3, hi, np.where(t > 1, lo, leg))], 1
        ),
    }
    # a turn at speed (lateral acceleration 0.5 m/s^2): roll is scored against its lean
    turn = np.stack([np.where(t > 1, 0.5, 0.0), np.where(t > 3, 1.0, 0.0), leg + 0 * t], 1)
    return [
        Scenario(
            f"track_{name}",
            "tracking",
            [
                Episode(0.0, _start(0.0, 0.0, leg, draw.uniform(), late), neutral, cmd)
                for _ in range(episodes)
            ],
        )
        for name, cmd, draw in [*((n, c, rng) for n, c in profiles.items()), ("turn_at_speed", turn, later)]
    ]
