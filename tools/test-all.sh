#!/usr/bin/env bash
# Installs the dependencies, builds fingertrack and runs the whole test suite, printing the time
# of each stage. This is the README's test command and exactly what CI (.ci/run) runs:
#   release   the optimised build and every test (unit, end to end, service, bad input, benchmarks' smoke tests)
#   sanitize  clang-14 with ASan+UBSan and libFuzzer: each fuzz target for 30 s
#   tsan      the tests of the threaded code under ThreadSanitizer
set -euo pipefail
cd "$(dirname "$0")/.."
stage() {
  local name=$1
  shift
  local start=$SECONDS
  echo "=== stage: $name"
  "$@"
  echo "=== stage: $name took $((SECONDS - start)) s"
}
stage install bash tools/install-deps.sh
stage configure cmake --preset release
stage build cmake --build --preset release
stage test ctest --preset release -j2
stage sanitize-configure cmake --preset sanitize
stage sanitize-build cmake --build --preset sanitize
stage fuzz ctest --preset fuzz -j2
stage tsan-configure cmake --preset tsan
stage tsan-build cmake --build --preset tsan
stage tsan-test ctest --preset tsan -j2
