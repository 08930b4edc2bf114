# Sourced by the scripts: puts the clone's virtual environment first on PATH (PAS_VENV, default
# .venv in the clone), as `source .venv/bin/activate` would. install_deps.sh creates it.
PAS_VENV="${PAS_VENV:-$(pwd)/.venv}"
if [ ! -x "$PAS_VENV/bin/python" ]; then
  echo "no virtual environment at $PAS_VENV: run bash scripts/install_deps.sh (or setup.sh) first" >&2
  exit 1
fi
export VIRTUAL_ENV="$PAS_VENV"
export PATH="$PAS_VENV/bin:$PATH"
unset PYTHONHOME
