#!/usr/bin/env bash
# Builds the core, the Python module and the ROS/LCM parts (scripts/build.sh), then runs ctest and
# pytest, in the clone's virtual environment (.venv, made by install_deps.sh / setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
source scripts/venv.sh
echo "== ctest"
ctest --test-dir build --output-on-failure -j"$(nproc)"
echo "== pytest"
python3 -m pytest -q
