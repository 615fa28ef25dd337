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

from twowheel import envs

# One env config for the whole suite, so it compiles once: default sensor noise; no random pushes
# (scenarios push on purpose); randomization ranges wide enough for every robustness variant, each
# episode picking its point in them (NEUTRAL = the nominal robot); commands as given (tracking).
# SUITE_OVERRIDES is what the suite changes in balance's defaults (reports show it), SUITE_ENV the
# config every rollout of the suite runs.
SUITE_OVERRIDES = {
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
SUITE_ENV = envs.resolve_config("balance", SUITE_OVERRIDES)
# nominal mass, COM, friction 1.0; flat (slope 0) and no bumps (height 0)
NEUTRAL = np.array([0.5, 0.5, 0.5, (1.0 - 0.3) / 0.9, 0.5, 0.5, 0.0, 0.0, 0.0, 0.5, 0.0])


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
    lo, hi = envs.default_config("balance").leg_range
    return np.array(
        [(pitch_deg / 45 + 1) / 2, (pitch_rate / 2 + 1) / 2, 0.5, seed_u, 0.5, (leg - lo) / (hi - lo), 0.0]
    )


def suite(name: str, episodes: int, seed: int = 0) -> list[Scenario]:
    """The scenarios of `name` (balance | drive | all), `episodes` per swept value."""
    rng = np.random.default_rng(seed)
    # Scenarios added to a suite draw from a stream of their own, so every earlier scenario keeps
    # its episodes and earlier reports stay comparable with new ones.
    later = np.random.default_rng([seed, 1])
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
        # The sweeps run to their ends so that their maxima tell controllers apart: tilts to 45 deg
        # (the last step below the 50 deg fall limit), kicks to 2 m/s (where every controller falls).
        tilt = []
        for deg in range(5, 50, 5):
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
            for speed in np.arange(1, 9) * 0.25:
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
        out += _tracking(episodes, rng, later, leg, neutral)
    if name in ("terrain", "all"):
        out += _terrain(episodes, rng, later, leg, neutral)
    return out


def _terrain(episodes: int, rng, later, leg: float, neutral: np.ndarray) -> list[Scenario]:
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
            start = _start(0.0, 0.0, leg, draw.uniform())
            heading = np.pi * (2 * start[3] - 1)  # task.reset_state's yaw
            model_u = neutral.copy()
            model_u[6] = slope / SUITE_ENV.slope_deg
            model_u[7] = ((heading + np.pi * downhill) / (2 * np.pi)) % 1.0
            model_u[8] = (heading / (2 * np.pi)) % 1.0  # the bumps follow each other along the heading
            model_u[10] = bump / SUITE_ENV.bump_height
            eps.append(Episode(slope or bump * 100, start, model_u, cmd))
        out.append(Scenario(f"terrain_{name}", "terrain", eps))
    return out


def _tracking(episodes: int, rng, later, leg: float, neutral: np.ndarray) -> list[Scenario]:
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
            [Episode(0.0, _start(0.0, 0.0, leg, draw.uniform()), neutral, cmd) for _ in range(episodes)],
        )
        for name, cmd, draw in [*((n, c, rng) for n, c in profiles.items()), ("turn_at_speed", turn, later)]
    ]
