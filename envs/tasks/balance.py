"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
"""

from envs.tasks.common import base_config


def default_config() -> dict:
    """Stand still at a random height per episode; the commands stay zero."""
    return base_config()
