"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
Its suite sweeps tilts and kicks to where controllers fail, and stands 30 s.
"""

from __future__ import annotations

import numpy as np

from .. import rewards
from ..config import EnvConfig
from ..scenario import Draws, Episode, Scenario, Suite
from ..task import Step, Task, sample_command, tipped_over

# Speed and position read the axle's true motion (envs/rewards.py). The position term is what holds
# the robot in place; the slip term stops the torque chatter that slips the wheels and walks the
# robot off, at 0.3 rather than drive's 1.0 because recovering a big tilt means driving the wheels
# at their traction limit. The runs behind each choice are in docs/experiments.md (odometry reward, slip).
REWARD_SCALES = {
    "alive": 1.0,
    "speed": 1.0,
    "yaw_rate": 0.0,
    "position": 1.0,
    "heading": 0.5,
    "height": 0.5,
    "pitch": 1.0,
    "pitch_rate": 0.05,
    "roll": 5.0,
    "slip": 0.3,
    "torque": 0.05,
    "action_rate": 0.1,
    "fall": 10.0,
}


def terms(ctx: Step) -> dict:
    """The wheel-legged robot's reward terms (envs/rewards.py), every one; drive weighs them too."""
    return {
        "alive": rewards.alive(ctx),
        "speed": rewards.speed(ctx),
        "yaw_rate": rewards.yaw_rate(ctx),
        "position": rewards.position(ctx),
        "heading": rewards.heading(ctx),
        "height": rewards.height(ctx),
        "pitch": rewards.pitch(ctx),
        "pitch_rate": rewards.pitch_rate(ctx),
        "roll": rewards.roll(ctx),
        "slip": rewards.slip(ctx),
        "torque": rewards.torque(ctx),
        "action_rate": rewards.action_rate(ctx),
        "fall": rewards.fall(ctx),
    }


def scenarios(d: Draws) -> list[Scenario]:
    """Tilts from 5 to 45 deg, kicks along the heading and the axle to 2 m/s, and 30 s standing.

    The sweeps run to their ends so that their maxima tell controllers apart: tilts to 45 deg (the
    last step below the 50 deg fall limit), kicks to 2 m/s (where every controller falls).
    """
    rng = d.rng
    tilt = []
    for deg in range(5, 50, 5):
        for i in range(d.episodes):
            rate = rng.uniform(-0.5, 0.5)
            start = d.start(deg * (1 if i % 2 == 0 else -1), rate, rng.uniform())
            rng.uniform()  # drawn and unused: the sweep keeps the episodes its published reports ran
            tilt.append(Episode(deg, start, d.model_u, d.hold(5)))
    out = [Scenario("tilt_recovery", "tilt", tilt)]
    for direction, (forward, sideways) in (("forward", (1.0, 0.0)), ("sideways", (0.0, 1.0))):
        push = []
        for kick in np.arange(1, 9) * 0.25:  # at 1 s, along the heading or the axle [m/s]
            for _ in range(d.episodes):
                start = d.start(seed_u=rng.uniform())
                push.append(Episode(kick, start, d.model_u, d.hold(5), 50, (kick * forward, kick * sideways)))
        out.append(Scenario(f"push_{direction}", "push", push))
    standing = [Episode(0.0, d.start(seed_u=rng.uniform()), d.model_u, d.hold(30)) for _ in range(d.episodes)]
    return [*out, Scenario("standing_30s", "standing", standing)]


TASK = Task(
    # Stand still at a random height per episode; the commands stay zero. Episodes start tilted up
    # to 40 deg, the eval's tilt sweep but for its last step (45 deg, kept past training to find
    # where controllers fail), so training meets the starts it is judged on (docs/experiments.md,
    # initial tilt).
    config=EnvConfig(task="balance", reward_scales=REWARD_SCALES, init_pitch_deg=40.0),
    terms=terms,
    terminated=tipped_over,
    sample_command=sample_command,
    suites=(Suite("balance", scenarios),),
    parity=("tilt", "push"),
)
