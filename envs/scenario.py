"""Eval scenarios as data: what a task's file gives (envs/tasks/) and train/eval runs and scores.

A scenario is a list of episodes, each fixed by its start (task.reset_state's uniforms), its model
draw (randomize's uniforms over the plant's ranges), a command schedule [T, 3] and an optional push
(a velocity kick to the base at one step). A task gives suites (`twowheel eval --suite NAME`), each
a function from the eval's `Draws` (its plant, episode count and random streams) to scenarios, so
the same definitions serve whichever plant an eval runs on. A scenario's `kind` says how
train/eval/evaluate.py scores it: tilt | push | standing | tracking | terrain | robust; any other
kind gets the figures every scenario has (success rate, control effort, peak torque, saturation).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from . import randomize
from .config import EnvConfig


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
    kind: str  # how it is scored (module docstring)
    episodes: list[Episode]
    # robust: the plant mismatch (draw, value) this scenario runs; None for the nominal plant
    mismatch: tuple[str, float] | None = None


@dataclasses.dataclass(frozen=True)
class Draws:
    """What a suite's episodes are made from: the plant, the episodes per swept value, random streams.

    The uniforms it makes are over `env`'s ranges (the eval's plant), so `start(pitch_deg=10)` is a
    10 deg start whatever the plant's init_pitch_deg.
    """

    env: EnvConfig  # the plant every episode runs on
    episodes: int  # per swept value
    rng: np.random.Generator  # the suite's stream
    # scenarios added to a suite draw from this one, so every earlier scenario keeps its episodes
    later: np.random.Generator
    model_u: np.ndarray  # [randomize.UNIFORMS] the plant's nominal draw
    latency_u: float  # task.reset_state's latency uniform of the plant's latency
    leg: float = 0.08  # the legs' start and commanded height [m]

    def steps(self, seconds: float) -> int:
        """Control steps in `seconds`."""
        return round(seconds / self.env.ctrl_dt)

    def times(self, seconds: float) -> np.ndarray:
        """[T] the control steps' times over `seconds` [s], from 0."""
        return np.arange(self.steps(seconds)) * self.env.ctrl_dt

    def hold(self, seconds: float, command: Sequence[float] | None = None) -> np.ndarray:
        """[T, 3] one command for `seconds`; by default: stand still at `leg`."""
        held = (0.0, 0.0, self.leg) if command is None else command
        return np.tile(np.array(held, dtype=float), (self.steps(seconds), 1))

    def start(
        self,
        pitch_deg: float = 0.0,
        pitch_rate: float = 0.0,
        seed_u: float = 0.5,
        latency_u: float | None = None,
    ) -> np.ndarray:
        """[RESET_UNIFORMS] a start at rest but for this tilt [deg] and pitch rate [rad/s], legs at
        `leg`; `seed_u` picks the heading (yaw = pi (2 u - 1)), `latency_u` (default: the plant's)
        the latency."""
        lo, hi = self.env.leg_range
        return np.array(
            [
                (pitch_deg / self.env.init_pitch_deg + 1) / 2,
                (pitch_rate / self.env.init_pitch_rate + 1) / 2,
                0.5,
                seed_u,
                0.5,
                (self.leg - lo) / (hi - lo),
                self.latency_u if latency_u is None else latency_u,
            ]
        )

    def on_terrain(self, start: np.ndarray, slope_deg: float, downhill: float, bump_m: float) -> np.ndarray:
        """[randomize.UNIFORMS] the nominal draw on a slope and bumps laid out from the start's heading.

        `downhill` turns the slope's fall line from the heading, in half turns (0.5: to the left);
        the bumps, `bump_m` high, follow each other along the heading.
        """
        heading = np.pi * (2 * start[3] - 1)  # task.reset_state's yaw
        model_u = self.model_u.copy()
        k = randomize.ROBOT_UNIFORMS  # terrain.UNIFORMS: slope, its direction, bump heading, phase, height
        model_u[k] = slope_deg / self.env.slope_deg
        model_u[k + 1] = ((heading + np.pi * downhill) / (2 * np.pi)) % 1.0
        model_u[k + 2] = (heading / (2 * np.pi)) % 1.0
        model_u[k + 4] = bump_m / self.env.bump_height
        return model_u


@dataclasses.dataclass(frozen=True)
class Suite:
    """A named suite of scenarios (`twowheel eval --suite NAME`), built for the eval's draws."""

    name: str
    scenarios: Callable[[Draws], list[Scenario]]
