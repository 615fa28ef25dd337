"""Layer 1: the learners, brax PPO (MJX) and SB3 PPO (C MuJoCo): a config in, parameters out."""
