"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
"""

from envs.tasks.common import base_config


def default_config() -> dict:
    """Stand still at a random height per episode; the commands stay zero."""
    cfg = base_config()
    # The position term reads the encoders' odometry, which a policy balancing on one wheel with the
    # other lifted and spun backwards keeps at 0 while it rolls away (session 5's GPU policy: 40 m
    # in the 30 s standing scenario). The speed term reads the axle's true speed: with it a CPU run
    # drifted 1.7 m instead of 10-12 m (BENCHMARKS.md, balance_standing_true_drift_m).
    # The speed kernel is flat a metre per second out: session 8's GPU runs found a fast one-wheel
    # gait there (the other wheel spun backwards to keep the odometry still) and drifted 15-46 m in
    # 30 s, with slip 0.1-0.3 alone. The squared error pays for every step back towards standing.
    cfg["reward_scales"].update(speed=1.0, speed_error=0.5, slip=0.1)
    return cfg
