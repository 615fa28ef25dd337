"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
"""

from ..config import REWARD_SCALES, EnvConfig


def default_config() -> EnvConfig:
    """Stand still at a random height per episode; the commands stay zero."""
    # Speed and position read the axle's true motion (task.ground_speed, task.travel_error):
    # encoder odometry pays for wheel spin, and a policy rewarded on it rides one wheel and spins
    # the other backwards while it rolls away. The position term is what holds the robot in place;
    # the slip term stops the torque chatter that slips the wheels and walks the robot off, at 0.3
    # rather than drive's 1.0 because recovering a big tilt means driving the wheels at their
    # traction limit. Episodes start tilted up to 40 deg, the eval's tilt sweep but for its last
    # step (45 deg, kept past training to find where controllers fail), so training meets the
    # starts it is judged on. The runs behind each choice are in docs/experiments.md (odometry
    # reward, slip, initial tilt).
    return EnvConfig(
        task="balance",
        reward_scales={**REWARD_SCALES, "speed": 1.0, "slip": 0.3},
        init_pitch_deg=40.0,
    )
