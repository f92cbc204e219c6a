# ctest bench_perf_smoke: runs `fingertrack-bench perf` on a small ring and checks its outputs:
# every headline key present and a finite number, the tables' rows there, the section written.
# No timing is asserted; the numbers come from `fingertrack-bench perf` itself.
#   cmake -DBENCH=path/to/fingertrack-bench -DOUT=dir -P perf_smoke.cmake
file(REMOVE_RECURSE "${OUT}")
file(MAKE_DIRECTORY "${OUT}")
set(kept "## Latency (issue 4)\n\nkept by the perf command\n")
file(WRITE "${OUT}/benchmarks.md" "# Benchmarks\n\n${kept}")
execute_process(
  COMMAND "${BENCH}" perf --ring-mib 48 --repeats 1 --distinct-pairs 6 --opencv-stride 16
          --json "${OUT}/perf.json" --markdown "${OUT}/benchmarks.md"
  RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE errors)
if(NOT status EQUAL 0)
  message(FATAL_ERROR "fingertrack-bench perf exited ${status}:\n${output}\n${errors}")
endif()
message(STATUS "${output}")

file(READ "${OUT}/perf.json" json)
foreach(key segment_vs_floor segment_speedup_vs_ccws segment_speedup_vs_contours pair_p50_us pair_p99_us
            pair_vs_floor_p50 pair_vs_floor_p99 pairs_per_s_1280 pairs_per_s_640 floor_us segment_us
            ccws_us contours_us floor_pair_us llc_bytes ring_bytes match50_p99_us match50_prior_p99_us
            match200_p99_us)
  string(JSON type ERROR_VARIABLE missing TYPE "${json}" ${key})
  if(missing)
    message(FATAL_ERROR "perf.json: ${key} missing: ${missing}")
  endif()
  # null is how the JSON writer spells a non-finite value.
  if(NOT type STREQUAL "NUMBER")
    message(FATAL_ERROR "perf.json: ${key} is ${type}, expected a finite number:\n${json}")
  endif()
  string(JSON value GET "${json}" ${key})
  if(NOT value GREATER 0)
    message(FATAL_ERROR "perf.json: ${key} = ${value}, expected > 0")
  endif()
endforeach()
foreach(table by_resolution by_clutter)
  string(JSON rows LENGTH "${json}" ${table})
  if(NOT rows EQUAL 4 AND NOT (table STREQUAL "by_resolution" AND rows EQUAL 3))
    message(FATAL_ERROR "perf.json: ${table} has ${rows} rows")
  endif()
  math(EXPR last "${rows} - 1")
  foreach(i RANGE ${last})
    foreach(key one_core_p50_us two_cores_p99_us floor_pair_p50_us pairs_per_s blobs_per_image
                matching_p50_us matching_p99_us)
      string(JSON type TYPE "${json}" ${table} ${i} ${key})
      if(NOT type STREQUAL "NUMBER")
        message(FATAL_ERROR "perf.json: ${table}[${i}].${key} is ${type}")
      endif()
    endforeach()
  endforeach()
endforeach()
# The figures the issue names but this command does not measure must not appear as placeholders.
foreach(key latency_p50_us)
  string(JSON value ERROR_VARIABLE missing GET "${json}" ${key})
  if(NOT missing)
    message(FATAL_ERROR "perf.json: ${key} present, but perf does not measure it")
  endif()
endforeach()

file(READ "${OUT}/benchmarks.md" doc)
string(FIND "${doc}" "## Performance (issue 7)" perf_at)
string(FIND "${doc}" "kept by the perf command" kept_at)
if(perf_at LESS 0 OR kept_at LESS 0)
  message(FATAL_ERROR "benchmarks.md lacks the Performance section or lost the kept one:\n${doc}")
endif()
