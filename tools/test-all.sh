#!/usr/bin/env bash
# Installs the dependencies, builds fingertrack and runs the whole test suite, printing the time
# of each stage. This is the README's test command and exactly what CI (.ci/run) runs.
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
