"""Balance: from a random tilt and velocity, stand upright, hold position and heading, take pushes.

"Hold position" is within the reference leash (base config, 0.25 m): a kick that carries the robot
further drags its post along, so it comes back at most that far instead of driving metres back.
"""

from twowheel.envs.tasks.common import base_config


def default_config() -> dict:
    """Stand still at a random height per episode; the commands stay zero."""
    cfg = base_config()
    # The speed and position terms read the axle's true speed and travel (task.ground_speed,
    # task.travel_error): policies rewarded on the encoders rode one wheel and spun the other
    # backwards, the odometry at 0 while they rolled away (sessions 5 and 8 on the GPU: 15-46 m in
    # the 30 s standing scenario). Without a position term they drift 8-15 m: it is what holds them.
    # The slip term stops the chatter that slips the wheels and walks the robot off (session 7): on
    # the CPU (session 9, BENCHMARKS.md ppo_balance_cpu_true_travel*) true travel alone drifted 6.7 m,
    # with slip 0.3 0.35 m, at the price of the 35-40 deg tilts (recoveries live at the traction
    # limit), which training started within 15 deg never met. Started within 40 deg, as the eval's
    # tilt sweep (5-40 deg), two seeds recovered 100% / 94% of it, drifting 2.4 / 0.73 m
    # (BENCHMARKS.md ppo_balance_cpu_true_travel_init_40*).
    cfg["reward_scales"].update(speed=1.0, slip=0.3)
    cfg["init_pitch_deg"] = 40.0
    return cfg
