"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes."""

from envs.tasks.common import base_config


def default_config() -> dict:
    """Stand still at a random height per episode; the commands stay zero."""
    return base_config()
