"""Layer 3: scenarios, rollouts on MJX and C MuJoCo, metrics, the report, time to LQR parity."""
