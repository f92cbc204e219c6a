#!/usr/bin/env bash
# Installs the dependencies, builds fingertrack and runs the whole test suite, printing the time
# of each stage. This is the README's test command and exactly what CI (.ci/run) runs (the fuzz
# targets' libFuzzer runs are not a stage yet: see README, "Reliability"):
#   release   the optimised build and every test (unit, end to end, service, bad input, benchmarks' smoke tests)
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
stage tsan-configure cmake --preset tsan
stage tsan-build cmake --build --preset tsan
stage tsan-test ctest --preset tsan -j2
