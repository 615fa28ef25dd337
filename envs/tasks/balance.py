"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
"""

from envs.tasks.common import base_config


def default_config() -> dict:
    """Stand still at a random height per episode; the commands stay zero."""
    cfg = base_config()
    # The speed term reads the axle's true speed (task.ground_speed), as the position term reads its
    # true travel (task.travel_error): policies rewarded on the encoders rode one wheel and spun the
    # other backwards, the odometry at 0 while they rolled away (sessions 5 and 8 on the GPU: 15-46 m
    # in the 30 s standing scenario). Without a position term at all they drift 8-15 m (session 9,
    # BENCHMARKS.md balance_standing_true_drift_m): it is what holds them in place.
    cfg["reward_scales"].update(speed=1.0)
    return cfg
