#!/usr/bin/env bash
# The fuzz stage of CI: builds the `sanitize` preset's fuzz targets (clang-14, libFuzzer, ASan +
# UBSan) and runs each for 30 s on its seed corpus (`ctest --preset fuzz`: the tests labelled
# fuzz, FT_FUZZ_SECONDS each), then prints every target's executions (libFuzzer's
# stat::number_of_executed_units) and the stage's time.
#   tools/fuzz-short.sh                 in build/sanitize (cmake --preset sanitize)
#   FT_SANITIZE_BUILD_DIR=DIR tools/fuzz-short.sh
#                                       in DIR, configured before with the preset's cache variables
# A crash, a sanitizer report, a leak or an input slower than 10 s fails the stage; libFuzzer
# writes the input to crash_NAME_* in DIR/tests/fuzz (add it to tests/fuzz/corpus/NAME/ once fixed).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS
dir=${FT_SANITIZE_BUILD_DIR:-}
if [ -z "$dir" ]; then
  dir=build/sanitize
  cmake --preset sanitize
  cmake --build --preset sanitize
  ctest_args=(--preset fuzz)
else
  cmake --build "$dir" --target fuzzers
  ctest_args=(--test-dir "$dir" -L fuzz --no-tests=error --output-on-failure)
fi
built=$SECONDS
rc=0
ctest "${ctest_args[@]}" -j2 || rc=$?
# Each test's output is in ctest's log; libFuzzer's final stats name the executions.
log="$dir/Testing/Temporary/LastTest.log"
if [ -f "$log" ]; then
  awk '/ Test: fuzz\./ { name = $NF } /stat::number_of_executed_units/ { printf "%-22s %12d executions\n", name, $2 }' "$log"
fi
echo "fuzz-short: build $((built - start)) s, fuzzing $((SECONDS - built)) s, total $((SECONDS - start)) s"
exit "$rc"
