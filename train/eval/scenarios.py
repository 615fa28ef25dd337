"""The suites: every controller meets the same episodes, seeds and noise.

The tasks give their suites (envs/tasks/, as envs/scenario.py data); this module adds the robust
suite (each plant mismatch alone, over whichever task) and `all`, and builds them on a plant: the
suite's env config, on which every controller runs. Both simulators take the same episodes through
`reset_with` / `reset(options=...)` (train/eval/rollout.py), so the comparison is exact: same torque
limits, control rate, sensor noise and latency for the LQR and every policy (the env config is the
plant's, not the controller's).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ... import envs
from ...envs import randomize, tasks
from ...envs.scenario import Draws, Episode, Scenario
from ...envs.task import Task
from ..config import ALL_SUITES

# One env config for the whole suite, so it compiles once: default sensor noise; no random pushes
# (scenarios push on purpose); randomization ranges wide enough for every plant the suites run,
# each episode picking its point in them (randomize.uniforms of the values it names); commands as
# given (tracking), never resampled. SUITE_OVERRIDES is what a suite changes in its task's defaults
# (reports show it), SUITE_ENV the config of the default task's plant (suite_env: with a user's).
SUITE_OVERRIDES = {
    "push_interval_s": 0.0,
    "command_resample_s": 0.0,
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
SUITE_ENV = envs.resolve_config(tasks.DEFAULT, SUITE_OVERRIDES)
ROBUST_SUITE = "robust"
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
ROBUST_KICK_S, ROBUST_STEP_S, ROBUST_S = 8.0, 10.0, 14.0  # kick; speed step (Task.robust_speed_step); end
DRIFT_FROM_S = 2.0  # drift is measured from here (the start's tilt caught) to the kick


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

    def draws(self, episodes: int, seed: int) -> Draws:
        """What a suite's episodes on this plant draw from: its nominal draw and the seed's streams."""
        streams = np.random.default_rng(seed), np.random.default_rng([seed, 1])
        return Draws(self.env, episodes, *streams, self.model_u(), self.latency_u())


NOMINAL = Plant(SUITE_ENV, {}, 0)


def suite_names() -> tuple[str, ...]:
    """Every suite `twowheel eval --suite` runs: the tasks' own, then robust and all."""
    return (*tasks.suites(), ROBUST_SUITE, ALL_SUITES)


def suite_task(name: str, trained: list[str]) -> Task:
    """The task whose plant (its config, its termination) a suite runs on: the task that gives it;
    robust and all, every task's, run on the first learned controller's (`trained`: their tasks),
    or on the default task for classical controllers alone."""
    given = tasks.suites()
    if name in given:
        return given[name][0]
    return tasks.get(trained[0] if trained else tasks.DEFAULT)


def suite_env(user: dict, task: str = tasks.DEFAULT) -> Plant:
    """The plant of `task` with a user's env overrides (`--env`, already validated): SUITE_OVERRIDES
    on the task's defaults, then theirs.

    A randomization range the user sets is their robot: its midpoint is the nominal episodes'
    value, and the suite's range widens to cover it; `latency_substeps_max` is their latency.
    Every other field is set as given (sensor noise, control period, fall angle, ...).
    """
    base = envs.resolve_config(task, SUITE_OVERRIDES)
    merged = base.to_dict()
    for key, value in user.items():  # groups (obs_noise, reward_scales) merge key by key
        merged[key] = {**merged[key], **value} if isinstance(value, dict) else value
    values = {}
    for draw, key in randomize.RANGE_KEY.items():
        if key not in user:
            continue
        lo, hi = randomize.value_range(envs.resolve_config(task, {key: user[key]}), draw)
        values[draw] = (lo + hi) / 2
        suite_lo, suite_hi = randomize.value_range(base, draw)
        if isinstance(user[key], list):
            merged[key] = [min(lo, suite_lo), max(hi, suite_hi)]
        else:  # a symmetric spread: mass_scale, com_shift, gyro_bias
            merged[key] = max(user[key], getattr(base, key))
    latency = int(user.get("latency_substeps_max", 0))
    merged["latency_substeps_max"] = max(latency, base.latency_substeps_max)
    return Plant(envs.resolve_config(task, merged), values, latency)


def suite(
    name: str, episodes: int, seed: int = 0, plant: Plant = NOMINAL, speed_step: float = 0.0
) -> list[Scenario]:
    """The scenarios of `name` (suite_names(); `all` is every other one), `episodes` per swept value.

    `plant` is the robot they run on (suite_env); `speed_step` [m/s] gives the robust suite's
    episodes a speed step after the kick (Task.robust_speed_step: for drive controllers). The suites
    of `all` draw in registry order from one pair of streams, as each suite alone draws from its own.

    Raises:
        ValueError: an unknown suite, named with the known ones.
    """
    if name not in suite_names():
        raise ValueError(f"unknown suite {name!r}; known: {', '.join(suite_names())}")
    draws = plant.draws(episodes, seed)
    out: list[Scenario] = []
    for given, (_, s) in tasks.suites().items():
        if name in (given, ALL_SUITES):
            out += s.scenarios(draws)
    if name in (ROBUST_SUITE, ALL_SUITES):
        robust = dataclasses.replace(draws, rng=np.random.default_rng([seed, 2]))
        out += _robust(robust, plant, speed_step)
    return out


def _robust(d: Draws, plant: Plant, speed_step: float) -> list[Scenario]:
    """Each plant mismatch alone: +-10 deg starts, standing, a kick along the heading (and a speed step)."""
    t = d.times(ROBUST_S)
    speed = np.where(t >= ROBUST_STEP_S, speed_step, 0.0)
    commands = np.stack([speed, 0 * t, d.leg + 0 * t], 1)
    kick = d.steps(ROBUST_KICK_S)
    cases = [("nominal", None)] + [(draw, v) for draw, values in ROBUST for v in values]
    out = []
    for draw, value in cases:
        model_u = plant.model_u() if draw in ("nominal", "latency") else plant.model_u(**{draw: value})
        late = plant.latency_u(value if draw == "latency" else None)
        eps = []
        for i in range(d.episodes):
            tilt = ROBUST_TILT_DEG * (1 if i % 2 == 0 else -1)
            start = d.start(tilt, 0.0, d.rng.uniform(), late)
            eps.append(Episode(tilt, start, model_u, commands, kick, (ROBUST_KICK_M_S, 0.0)))
        name = "robust_nominal" if value is None else f"robust_{draw}_{value:g}"
        out.append(Scenario(name, "robust", eps, None if value is None else (draw, float(value))))
    return out
