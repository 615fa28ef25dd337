#!/usr/bin/env bash
# The README's test command: set up, lint, run the test suite (CPU).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export JAX_PLATFORMS=${JAX_PLATFORMS:-cpu} MUJOCO_GL=${MUJOCO_GL:-egl}
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/.jax_cache}
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# Two workers (the CI host's 2 cores): compiles are single-threaded, so most of the suite runs
# twice as fast; conftest.py groups the tests that share a run onto one worker.
.venv/bin/python -m pytest -n "${TEST_WORKERS:-2}" --dist loadgroup "$@"
