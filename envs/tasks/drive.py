"""Drive: track commanded forward speed, yaw rate and body height, resampled during an episode.

Balance's reward terms, weighed for tracking. Its suites: command tracking on the flat (drive) and
on slopes, ramps and bumps (terrain).
"""

from __future__ import annotations

import numpy as np

from ..config import EnvConfig
from ..scenario import Draws, Episode, Scenario, Suite
from ..task import Task, sample_command, tipped_over
from . import balance

# No position term: tracking the speed command is what drive asks, and a position term on top
# paid the policy for spinning its wheels in place (docs/experiments.md, "drive position term").
# The slip penalty takes away what spinning buys; balance takes less of it (0.3), since recovering
# a big tilt or kick means driving the wheels at their traction limit.
REWARD_SCALES = {
    **balance.REWARD_SCALES,
    "speed": 1.5,
    "yaw_rate": 0.75,
    "position": 0.0,
    "heading": 0.2,
    "slip": 1.0,
}


def tracking(d: Draws) -> list[Scenario]:
    """Speed and yaw-rate steps, a speed ramp, a height change while driving, a turn at speed (10 s)."""
    t, leg = d.times(10), d.leg
    lo, hi = d.env.leg_range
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
    cases = [*((name, cmd, d.rng) for name, cmd in profiles.items()), ("turn_at_speed", turn, d.later)]
    return [
        Scenario(
            f"track_{name}",
            "tracking",
            [Episode(0.0, d.start(seed_u=draw.uniform()), d.model_u, cmd) for _ in range(d.episodes)],
        )
        for name, cmd, draw in cases
    ]


def terrain(d: Draws) -> list[Scenario]:
    """Side slope, ramp up and down, a washboard of bumps: driving forward at `speed` over 8 s.

    Slopes and bumps are laid out relative to each episode's random heading.
    """
    t = d.times(8)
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
        cmd = np.stack([np.clip(t - 0.5, 0, 1) * speed, np.where(t > 2, turn, 0.0), d.leg + 0 * t], 1)
        draw = d.later if turn else d.rng
        eps = []
        for _ in range(d.episodes):
            start = d.start(seed_u=draw.uniform())
            eps.append(Episode(slope or bump * 100, start, d.on_terrain(start, slope, downhill, bump), cmd))
        out.append(Scenario(f"terrain_{name}", "terrain", eps))
    return out


TASK = Task(
    # Commands change every few seconds; a fifth of them say 'stand still'.
    config=EnvConfig(
        task="drive",
        init_pitch_deg=10.0,
        command_speed=1.0,
        command_yaw_rate=1.5,
        command_still_prob=0.2,
        command_resample_s=4.0,
        episode_s=12.0,
        reward_scales=REWARD_SCALES,
    ),
    terms=balance.terms,
    terminated=tipped_over,
    sample_command=sample_command,
    suites=(Suite("drive", tracking), Suite("terrain", terrain)),
    parity=("tracking",),
    robust_speed_step=0.5,
)
