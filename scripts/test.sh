#!/usr/bin/env bash
# The README's test command: set up, lint, run the test suite (CPU).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export JAX_PLATFORMS=${JAX_PLATFORMS:-cpu} MUJOCO_GL=${MUJOCO_GL:-egl}
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/.jax_cache}
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# Two workers, one per core of the CI host: a single process leaves a core idle through much of
# XLA's compiling (750 s serial, 648 s on two workers: docs/experiments.md E149); conftest.py
# groups the tests that share a run onto one worker.
.venv/bin/python -m pytest -n "${TEST_WORKERS:-2}" --dist loadgroup "$@"
