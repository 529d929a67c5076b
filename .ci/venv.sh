# Source this: makes or reuses .venv for the Python reference, installs
# pyref/requirements.txt, puts .venv/bin first on PATH and points pyo3 at it.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
py=${PYTHON:-python3}
if ! command -v "$py" >/dev/null 2>&1; then
  echo "error: $py not found; install CPython 3 with the venv module (or set PYTHON=...)" >&2
  return 1 2>/dev/null || exit 1
fi
if [ ! -x "$root/.venv/bin/python" ]; then
  echo "== creating .venv with $("$py" -c 'import sys; print(sys.executable, sys.version.split()[0])')"
  "$py" -m venv "$root/.venv"
fi
echo "== installing pyref/requirements.txt into .venv"
"$root/.venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/pyref/requirements.txt"
export PATH="$root/.venv/bin:$PATH"
export PYO3_PYTHON="$root/.venv/bin/python"
unset PYTHONHOME PYTHONPATH
"$root/.venv/bin/python" -c 'import numpy, scipy; print("== python reference:", "numpy", numpy.__version__, "scipy", scipy.__version__)'
