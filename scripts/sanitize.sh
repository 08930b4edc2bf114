#!/usr/bin/env bash
# Sanitizer build and run: the C++ core, its GoogleTest suite and the pas._core Python module with
# AddressSanitizer + UndefinedBehaviorSanitizer (float-divide-by-zero included, every report
# fatal), then
#   1. ctest on the C++ suite (LeakSanitizer on), and
#   2. pytest on the Python tests of the core with the ASan module and libasan preloaded into
#      the interpreter (leak detection off: CPython's arenas are not leaks).
#
# The module is built into build-asan/py/pas (PAS_PYTHON_OUTPUT_DIR), next to symlinks of the pure
# Python sources, so the normal build in python/pas is never touched.
#
# Usage:  scripts/sanitize.sh [--cpp-only] [extra pytest args]
#   PAS_SANITIZE_JOBS=2 (default) build jobs;  PAS_SLOW=1 also runs the slow reliability tests.
# Needs: g++ with libasan/libubsan (Debian: build-essential), cmake, Eigen, GoogleTest, pybind11.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/venv.sh
ROOT=$(pwd)
BUILD=${PAS_SANITIZE_BUILD:-build-asan}
JOBS=${PAS_SANITIZE_JOBS:-2}
CPP_ONLY=0
WITH_ROS=0
while [ $# -gt 0 ]; do
  case "$1" in
    --cpp-only) CPP_ONLY=1; shift ;;
    --with-ros) WITH_ROS=1; shift ;;
    *) break ;;
  esac
done

SITE=$(python3 -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
# float-cast-overflow is not part of -fsanitize=undefined in GCC; grid and beam indices are
# computed in double and cast, so it is added here.
nice -n 19 cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPAS_SANITIZE=ON \
  -DCMAKE_CXX_FLAGS="-fsanitize=float-cast-overflow" \
  -DPAS_BUILD_TESTS=ON -DPAS_BUILD_PYTHON=ON -DPAS_PYTHON_OUTPUT_DIR="$ROOT/$BUILD/py/pas" \
  -DCMAKE_PREFIX_PATH="$SITE" -Dpybind11_DIR="$(python3 -m pybind11 --cmakedir)" \
  -DPython_EXECUTABLE="$(command -v python3)" >/dev/null
TARGETS=(pas_core_tests _core)
grep -q "pas_deploy_tests" "$BUILD/CMakeCache.txt" "$BUILD"/cpp/ros/Makefile 2>/dev/null \
  && TARGETS+=(pas_deploy_tests)
[ "$WITH_ROS" = 1 ] && TARGETS+=(pas_driver pas_fake_robot)
nice -n 19 cmake --build "$BUILD" -j"$JOBS" --target "${TARGETS[@]}"

# Every sanitizer report is fatal (-fno-sanitize-recover=all in CMakeLists.txt; halt_on_error).
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
echo "== ctest (ASan + UBSan + LSan)"
ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1" \
  nice -n 19 ctest --test-dir "$BUILD" --output-on-failure -j"$JOBS"
[ "$CPP_ONLY" = 1 ] && exit 0

# Shadow package: every pure-Python file of python/pas plus the ASan _core.
PKG="$BUILD/py/pas"
mkdir -p "$PKG"
for f in python/pas/*; do
  case "$(basename "$f")" in _core*.so|__pycache__) continue ;; esac
  ln -sfn "$ROOT/$f" "$PKG/$(basename "$f")"
done
ls "$PKG"/_core*.so >/dev/null

# libstdc++ is preloaded too: python3 does not link it, and ASan resolves its __cxa_throw
# interceptor at start-up (without it the first C++ exception aborts: "real___cxa_throw != 0").
PRELOAD="$(g++ -print-file-name=libasan.so) $(g++ -print-file-name=libstdc++.so.6)"
echo "== pytest with the ASan module (preloaded: $PRELOAD)"
# The core's Python tests; torch-free, so nothing else in the process is uninstrumented C++ that
# ASan could misjudge. -p no:cacheprovider keeps the run from touching .pytest_cache.
PYTEST_FILES=(tests/test_core_reference.py tests/test_envs.py tests/test_orca.py
              tests/reliability/test_core_property.py tests/reliability/test_grid_fuzz.py
              tests/reliability/test_bindings_fuzz.py)
# Reports go to $BUILD/asan.<pid> as well: pytest captures fd 2, so an abort inside a test would
# otherwise lose the report.
rm -f "$BUILD"/asan.*
LD_PRELOAD="$PRELOAD" \
ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:allocator_may_return_null=1:log_path=$ROOT/$BUILD/asan" \
UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:log_path=$ROOT/$BUILD/asan" \
PAS_EXPECT_ASAN=1 \
  nice -n 19 python3 -m pytest -q -p no:cacheprovider -o pythonpath="$BUILD/py" \
  "${PYTEST_FILES[@]}" "$@" || { cat "$BUILD"/asan.* 2>/dev/null | head -60; exit 1; }
if ls "$BUILD"/asan.* >/dev/null 2>&1; then cat "$BUILD"/asan.*; exit 1; fi

if [ "$WITH_ROS" = 1 ]; then
  # The end-to-end chain with the ASan driver and fake robot. Their package is moved out of
  # <build>/ros/pas_ros so that tests/test_ros_chain.py never picks the ASan nodes up by itself.
  rm -rf "$BUILD/ros_asan/pas_ros" && mkdir -p "$BUILD/ros_asan"
  mv "$BUILD/ros/pas_ros" "$BUILD/ros_asan/pas_ros"
  echo "== test_ros_chain.py with the ASan pas_driver and pas_fake_robot"
  PAS_ROS_PACKAGE_DIR="$ROOT/$BUILD/ros_asan/pas_ros" \
  ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:log_path=$ROOT/$BUILD/ros_asan/asan" \
    nice -n 19 python3 -m pytest -q -p no:cacheprovider tests/test_ros_chain.py
  if ls "$BUILD"/ros_asan/asan.* >/dev/null 2>&1; then
    echo "sanitizer reports from the ROS nodes:"; cat "$BUILD"/ros_asan/asan.*; exit 1
  fi
fi
echo "sanitize.sh: clean"
