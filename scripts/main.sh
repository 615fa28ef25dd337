#!/usr/bin/env bash
# The README's main job: set up, train the default balancing policy (CPU-sized config unless a
# GPU is there: then configs/balance.yaml), evaluate it against the LQR, export it to torch.
# Everything lands in one run directory under checkpoints/; extra arguments are config overrides.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/.jax_cache}
config=configs/balance_quick.yaml
if .venv/bin/python -c "import jax, sys; sys.exit(0 if jax.default_backend() == 'gpu' else 1)" 2>/dev/null; then
  config=configs/balance.yaml
fi
.venv/bin/twowheel train "$config" "$@"
