# ctest bench_latency_smoke: runs `fingertrack-bench latency` for 2 s and checks its outputs.
#   cmake -DBENCH=path/to/fingertrack-bench -DOUT=dir -P latency_smoke.cmake
file(REMOVE_RECURSE "${OUT}")
file(MAKE_DIRECTORY "${OUT}")
# Another command's section already in the document must survive.
set(kept "## Tracking (issue 3)\n\nkept by the latency command\n")
file(WRITE "${OUT}/benchmarks.md" "# Benchmarks\n\n${kept}")
execute_process(
  COMMAND "${BENCH}" latency --seconds 2 --baseline-seconds 1 --prerender-frames 24
          --json "${OUT}/latency.json" --markdown "${OUT}/benchmarks.md"
  RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE errors)
if(NOT status EQUAL 0)
  message(FATAL_ERROR "fingertrack-bench latency exited ${status}:\n${output}\n${errors}")
endif()
message(STATUS "${output}")

file(READ "${OUT}/latency.json" json)
foreach(key sets_tracked sets_expected latency_p50_us latency_p99_us latency_samples processing_p50_us
            processing_p99_us sets_dropped messages_dropped)
  string(JSON value ERROR_VARIABLE missing GET "${json}" daemon ${key})
  if(missing)
    message(FATAL_ERROR "latency.json: daemon.${key} missing: ${missing}")
  endif()
endforeach()
foreach(key poses_received due_to_received_p50_us due_to_received_p99_us due_to_received_max_us status_messages)
  string(JSON value ERROR_VARIABLE missing GET "${json}" subscriber ${key})
  if(missing)
    message(FATAL_ERROR "latency.json: subscriber.${key} missing: ${missing}")
  endif()
endforeach()
string(JSON baseline_sets GET "${json}" baseline sets)
string(JSON tracked GET "${json}" daemon sets_tracked)
string(JSON samples GET "${json}" daemon latency_samples)
string(JSON received GET "${json}" subscriber poses_received)
string(JSON status_messages GET "${json}" subscriber status_messages)
foreach(count tracked samples received status_messages baseline_sets)
  if(NOT ${${count}} GREATER 0)
    message(FATAL_ERROR "latency.json: ${count} = ${${count}}, expected > 0:\n${json}")
  endif()
endforeach()
# 2 s at 120 fps: the daemon tracks every set it was given (an offline source never drops).
string(JSON expected GET "${json}" daemon sets_expected)
if(NOT tracked EQUAL expected OR NOT expected EQUAL 240)
  message(FATAL_ERROR "latency.json: sets_tracked ${tracked}, sets_expected ${expected} (240)")
endif()

file(READ "${OUT}/benchmarks.md" doc)
string(FIND "${doc}" "## Latency (issue 4)" latency_at)
string(FIND "${doc}" "kept by the latency command" kept_at)
if(latency_at LESS 0 OR kept_at LESS 0 OR latency_at LESS kept_at)
  message(FATAL_ERROR "benchmarks.md lacks the Latency section after the kept one:\n${doc}")
endif()
