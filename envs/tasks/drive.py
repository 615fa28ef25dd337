"""Drive: track commanded forward speed, yaw rate and body height, resampled during an episode."""

from twowheel.envs.tasks.common import base_config


def default_config() -> dict:
    """Commands change every few seconds; a fifth of them say 'stand still'."""
    cfg = base_config()
    cfg.update(
        init_pitch_deg=10.0,
        command_speed=1.0,
        command_yaw_rate=1.5,
        command_still_prob=0.2,
        command_resample_s=4.0,
        episode_s=12.0,
    )
    # No position term: on the encoders' odometry (what it read until session 9; now the true travel,
    # not yet tried in drive) a policy was paid for spinning its wheels in place (H200, 50M steps,
    # reference leash 0.25 m: tracking error 1.13 with the term, 0.34 without; with the slip penalty
    # as well, 0.168 against the LQR's 0.165 at 50M steps on an H100, and 0.141 for the shipped
    # 105.8M-step run). The slip penalty takes away what spinning buys; balance takes less of it
    # (0.3), since recovering a big tilt or kick means driving the wheels at their traction limit.
    cfg["reward_scales"].update(speed=1.5, yaw_rate=0.75, position=0.0, heading=0.2, slip=1.0)
    return cfg
