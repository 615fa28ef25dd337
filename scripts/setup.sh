#!/usr/bin/env bash
# Creates .venv in the repo (once) and installs the project from pyproject.toml into it.
# pip's own chatter (index locations, setuptools' editable-install notice) goes to
# .venv/install.log; it is printed only if the install fails.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import twowheel.envs, twowheel.train, pytest, xdist" 2>/dev/null; then
  echo "setup: installing twowheel and its dependencies into .venv (first run only, a few minutes)"
  python3 -m venv .venv
  if ! { .venv/bin/python -m pip install -q --upgrade pip && .venv/bin/python -m pip install -q -e '.[dev]'; } \
    > .venv/install.log 2>&1; then
    tail -n 40 .venv/install.log >&2
    echo "setup: pip install failed; the whole log is .venv/install.log" >&2
    exit 1
  fi
fi
