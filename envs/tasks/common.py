"""Defaults shared by every task; a task module changes only what makes it that task."""

from envs.robot import CONTROL_DT


def base_config() -> dict:
    """The default env config (flat keys, plain values; `twowheel train` validates against it)."""
    return {
        "ctrl_dt": CONTROL_DT,  # control period [s]; physics substeps = ctrl_dt / MJCF timestep
        "episode_s": 10.0,  # episode length of the Gymnasium env [s] (Brax: train.episode_length)
        # Start: tilted about the axle, rolling and turning, legs anywhere in leg_range.
        "init_pitch_deg": 15.0,
        "init_pitch_rate": 1.0,
        "init_speed": 0.3,
        "init_yaw_rate": 0.5,
        "leg_range": [0.02, 0.14],
        "fall_deg": 50.0,
        # Commands: forward speed [m/s], yaw rate [rad/s], height = leg target [m] in leg_range.
        "command_speed": 0.0,
        "command_yaw_rate": 0.0,
        "command_still_prob": 1.0,
        "command_resample_s": 0.0,  # 0: one command per episode
        # Robustness: pushes (velocity kicks to the base), latency, sensor noise, randomization.
        "push_interval_s": 3.0,  # mean time between pushes; 0 disables
        "push_speed": 0.4,  # largest kick [m/s] (impulse = body mass * kick)
        "latency_substeps_max": 1,  # action applied 0..N physics steps late
        "obs_noise": {
            "gravity": 0.02,
            "gyro": 0.05,
            "wheel_speed": 0.2,
            "leg_pos": 0.01,
            "leg_vel": 0.02,
            "pos_error": 0.01,
            "heading_error": 0.01,
        },
        "randomize": True,
        "mass_scale": 0.15,  # body mass and inertia x U(1 - s, 1 + s)
        "com_shift": 0.02,  # body COM shift along x and y, U(-s, s) [m]
        "friction": [0.7, 1.2],  # wheel-floor sliding friction (the eval suite goes to 0.3)
        "motor_strength": [0.85, 1.1],  # wheel torque per command
        "leg_stiffness": [0.8, 1.2],  # leg servo kp and kv scale
        "reward_scales": {
            "alive": 1.0,
            "speed": 0.0,
            "yaw_rate": 0.0,
            "position": 1.0,
            "heading": 0.5,
            "height": 0.5,
            "pitch": 1.0,
            "pitch_rate": 0.05,
            "roll": 5.0,
            "torque": 0.05,
            "action_rate": 0.1,
            "fall": 10.0,
        },
    }
