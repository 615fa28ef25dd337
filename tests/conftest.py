"""Shared fixtures: compiled MJX functions are built once per test run (compiles cost 10-60 s)."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MUJOCO_GL", "egl")
