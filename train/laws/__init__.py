"""Layer 1: the control laws: LQR, Kalman filter, their torch forms, the policy MLP in torch."""
