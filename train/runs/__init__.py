"""Layer 0: run directories: atomic writes, checkpoints, locks, metrics, stop signals, policy files."""
