#!/usr/bin/env bash
# Builds the core, the Python module and the ROS/LCM parts, then runs ctest and pytest.
# In the clone's virtual environment (.venv, made by install_deps.sh / setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/venv.sh
SITE=$(python3 -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$SITE" \
      -Dpybind11_DIR="$(python3 -m pybind11 --cmakedir)" -DPython_EXECUTABLE="$(command -v python3)"
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)"
python3 -m pytest -q
