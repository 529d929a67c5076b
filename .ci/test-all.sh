#!/usr/bin/env bash
# The one command that runs every test (README "Tests"); `.ci/run` calls exactly this.
#
# It makes (or reuses) the virtual environment `.venv` for the Python reference, installs
# pyref/requirements.txt into it, puts its bin/ first on PATH (the embedded interpreter then
# uses the venv's packages) and builds pyo3 against it, then runs the whole Rust suite,
# which includes the Rust <-> Python equivalence tests.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
py=${PYTHON:-python3}
if ! command -v "$py" >/dev/null 2>&1; then
  echo "error: $py not found; install CPython 3 with the venv module (or set PYTHON=...)" >&2
  exit 1
fi
if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv with $($py -c 'import sys; print(sys.executable, sys.version.split()[0])')"
  "$py" -m venv .venv
fi
echo "== installing pyref/requirements.txt into .venv"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r pyref/requirements.txt
export PATH="$root/.venv/bin:$PATH"
export PYO3_PYTHON="$root/.venv/bin/python"
unset PYTHONHOME PYTHONPATH
.venv/bin/python -c 'import numpy, scipy; print("== python reference:", "numpy", numpy.__version__, "scipy", scipy.__version__)'
cargo test --workspace
