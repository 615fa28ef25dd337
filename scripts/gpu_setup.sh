# Sourced by the GPU scripts (`source scripts/gpu_setup.sh LOG`): installs the carried wheels (.whl/:
# the dependencies the offline GPU machine lacks, for its Python, with an install.sh) and the project
# itself, as the package `twowheel` (offline: setuptools is on that machine), into /tmp/site, logging
# to LOG. Without .whl/ it does nothing.
if [ -f .whl/install.sh ]; then
  bash .whl/install.sh >> "$1" 2>&1
  python3 -m pip install -q --no-deps --no-build-isolation --target /tmp/site . >> "$1" 2>&1
  rm -rf build
  export PYTHONPATH=/tmp/site
fi
