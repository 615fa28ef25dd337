"""Drive: track commanded forward speed, yaw rate and body height, resampled during an episode."""

from ..config import REWARD_SCALES, EnvConfig


def default_config() -> EnvConfig:
    """Commands change every few seconds; a fifth of them say 'stand still'."""
    # No position term: tracking the speed command is what drive asks, and a position term on top
    # paid the policy for spinning its wheels in place (docs/experiments.md, "drive position
    # term"). The slip penalty takes away what spinning buys; balance takes less of it (0.3),
    # since recovering a big tilt or kick means driving the wheels at their traction limit.
    scales = {"speed": 1.5, "yaw_rate": 0.75, "position": 0.0, "heading": 0.2, "slip": 1.0}
    return EnvConfig(
        task="drive",
        init_pitch_deg=10.0,
        command_speed=1.0,
        command_yaw_rate=1.5,
        command_still_prob=0.2,
        command_resample_s=4.0,
        episode_s=12.0,
        reward_scales={**REWARD_SCALES, **scales},
    )
