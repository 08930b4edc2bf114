#!/usr/bin/env bash
# libFuzzer (clang, ASan + UBSan incl. float-divide-by-zero) on the guarded C++ LCM decoders and on
# the LaserScan -> grid path of the driver and the core.
#
#   tests/reliability/fuzz/run_fuzzers.sh [RUNS]     RUNS per fuzzer, default 1000000
#   PAS_FUZZ_SECONDS=60 ...                           cap each fuzzer's time instead (-max_total_time)
#
# Needs clang++ with libFuzzer (Debian: apt-get install clang-14 libclang-rt-14-dev) and the lcm
# wheel (lcm-gen and lcm_coretypes.h). Builds into build-fuzz/ (git-ignored). Reads the committed
# seeds in tests/reliability/corpus/{lcm/*,scan}; new interesting inputs go to build-fuzz/corpus-*;
# a crasher is written to build-fuzz/ and must be copied into the committed corpus as a
# regression seed. Limits: -malloc_limit_mb=16 (no single allocation above 16 MB: a decoder that
# trusted a length field would trip it at once), -rss_limit_mb=2048. Prints per fuzzer: runs,
# time, peak RSS; exits non-zero on any finding.
set -euo pipefail
cd "$(dirname "$0")/../../.."
ROOT=$(pwd)
RUNS=${1:-1000000}
OUT=build-fuzz
CXX=${CXX_FUZZ:-$(command -v clang++ || command -v clang++-14 || true)}
[ -n "$CXX" ] || { echo "clang++ not found (apt-get install clang-14 libclang-rt-14-dev)"; exit 2; }
SITE=$(python3 -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
LCMGEN=$(command -v lcm-gen || echo "$SITE/bin/lcm-gen")
mkdir -p "$OUT/gen"
"$LCMGEN" --cpp --cpp-hpath "$OUT/gen" msgs/*.lcm

FLAGS=(-std=c++17 -O1 -g -fno-omit-frame-pointer
       -fsanitize=fuzzer,address,undefined,float-divide-by-zero,float-cast-overflow
       -fno-sanitize-recover=all -ffp-contract=off
       -Icpp/include -Icpp/ros/include -I"$OUT/gen" -I"$SITE/include" -I/usr/include/eigen3)
CORE=(cpp/src/grid.cc cpp/src/laser.cc)
DEPLOY=(cpp/ros/src/lcm_guard.cc cpp/ros/src/scan_conversion.cc cpp/ros/src/cluster_detector.cc)

build() {  # name, extra flags..., sources...
  local name=$1; shift
  if [ ! -x "$OUT/$name" ] || [ -n "$(find "$@" cpp/include cpp/ros/include tests/reliability/fuzz \
        -newer "$OUT/$name" -name '*.[ch]*' 2>/dev/null | head -1)" ]; then
    echo "== building $name"
    nice -n 19 "$CXX" "${FLAGS[@]}" "$@" -o "$OUT/$name"
  fi
}
build lcm_observation_fuzzer -DPAS_FUZZ_TYPE=0 tests/reliability/fuzz/lcm_guard_fuzzer.cc cpp/ros/src/lcm_guard.cc
build lcm_velocity_cmd_fuzzer -DPAS_FUZZ_TYPE=1 tests/reliability/fuzz/lcm_guard_fuzzer.cc cpp/ros/src/lcm_guard.cc
build lcm_heartbeat_fuzzer -DPAS_FUZZ_TYPE=2 tests/reliability/fuzz/lcm_guard_fuzzer.cc cpp/ros/src/lcm_guard.cc
build scan_grid_fuzzer tests/reliability/fuzz/scan_grid_fuzzer.cc "${CORE[@]}" \
  cpp/ros/src/scan_conversion.cc cpp/ros/src/cluster_detector.cc

export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
# A small quarantine so that peak RSS measures what the code keeps, not ASan's freed-memory cache.
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:quarantine_size_mb=4"
LIMIT=()
[ -n "${PAS_FUZZ_SECONDS:-}" ] && LIMIT=(-max_total_time="$PAS_FUZZ_SECONDS")
status=0
run() {  # fuzzer, committed corpus folder, 1 = peak RSS growth must stay <= 16 MB
  local name=$1 seeds=$2 limit_growth=${3:-0} work="$OUT/corpus-$1"
  mkdir -p "$work" "$seeds"
  echo "== $name: $RUNS runs"
  local t0=$SECONDS
  if ! nice -n 19 "$OUT/$name" "$work" "$seeds" -runs="$RUNS" "${LIMIT[@]}" -malloc_limit_mb=16 \
       -rss_limit_mb=2048 -max_len=4096 -print_final_stats=1 -artifact_prefix="$OUT/$name-" \
       >"$OUT/$name.log" 2>&1; then
    status=1
    echo "FINDING in $name: see $OUT/$name.log"; tail -30 "$OUT/$name.log"
  fi
  local runs peak init
  runs=$(grep -o 'stat::number_of_executed_units:[[:space:]]*[0-9]*' "$OUT/$name.log" | grep -o '[0-9]*$' || echo "?")
  peak=$(grep -o 'stat::peak_rss_mb:[[:space:]]*[0-9]*' "$OUT/$name.log" | grep -o '[0-9]*$' || echo 0)
  init=$(grep -o 'INITED.*rss: [0-9]*Mb' "$OUT/$name.log" | grep -o '[0-9]*Mb$' | tr -d Mb || echo 0)
  echo "   $name: $runs runs in $((SECONDS - t0)) s, RSS ${init} MB after the seeds, peak ${peak} MB" \
       "(growth $((peak - init)) MB), $( [ $status = 0 ] && echo "0 crashes" || echo "FINDINGS")"
  if [ "$limit_growth" = 1 ] && [ $((peak - init)) -gt 16 ]; then
    echo "   $name: peak RSS grew by more than 16 MB"; status=1
  fi
}
run lcm_observation_fuzzer tests/reliability/corpus/lcm/observation_t 1
run lcm_velocity_cmd_fuzzer tests/reliability/corpus/lcm/velocity_cmd_t 1
run lcm_heartbeat_fuzzer tests/reliability/corpus/lcm/heartbeat_t 1
run scan_grid_fuzzer tests/reliability/corpus/scan
exit $status
