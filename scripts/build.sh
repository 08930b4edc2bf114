#!/usr/bin/env bash
# CMake build of the clone into build/ (in the clone's .venv): the C++ core and its tests, the
# pas._core module next to the sources (python/pas), the LCM types, and the ROS 1 driver, fake
# robot and pas_replay as package pas_ros in build/ros/pas_ros. scripts/test.sh runs it first.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/venv.sh
SITE=$(python3 -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
echo "== cmake: configure and build build/ ($(nproc) jobs)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$SITE" \
      -Dpybind11_DIR="$(python3 -m pybind11 --cmakedir)" -DPython_EXECUTABLE="$(command -v python3)"
cmake --build build -j"$(nproc)"
