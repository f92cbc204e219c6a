# ctest bench_calibration_smoke: runs `fingertrack-bench calibration` on a short wave and checks its
# outputs: one object per scenario under `scenarios` with every figure, the Markdown section, and
# a bad option refused with exit code 2. The goals are asserted by tests/calibration.
#   cmake -DBENCH=path/to/fingertrack-bench -DOUT=dir -P calibration_smoke.cmake
file(REMOVE_RECURSE "${OUT}")
file(MAKE_DIRECTORY "${OUT}")
set(kept "## Tracking (issue 3)\n\nkept by the calibration command\n")
file(WRITE "${OUT}/benchmarks.md" "# Benchmarks\n\n${kept}")
execute_process(
  COMMAND "${BENCH}" calibration --scenario converging --scenario near_parallel --samples 600
          --glove-frames 200 --wand-frames 100 --json "${OUT}/calibration.json" --markdown "${OUT}/benchmarks.md"
  RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE errors)
if(NOT status EQUAL 0)
  message(FATAL_ERROR "fingertrack-bench calibration exited ${status}:\n${output}\n${errors}")
endif()
message(STATUS "${output}")

file(READ "${OUT}/calibration.json" json)
foreach(scenario converging near_parallel)
  foreach(key samples reprojection_rmse_px reprojection_ratio focal_sigma_pct focal_error_pct rotation_error_deg
              translation_direction_error_deg baseline_error_pct baseline_error_pct_tape
              baseline_error_pct_glove_wand triangulation_ratio seconds cpu_seconds)
    string(JSON value ERROR_VARIABLE missing GET "${json}" scenarios ${scenario} ${key})
    if(missing OR value STREQUAL "null")
      message(FATAL_ERROR "calibration.json: scenarios.${scenario}.${key} missing or not finite: ${missing}")
    endif()
  endforeach()
  string(JSON samples GET "${json}" scenarios ${scenario} samples)
  if(NOT samples EQUAL 600)
    message(FATAL_ERROR "calibration.json: ${scenario} has ${samples} samples, expected 600")
  endif()
endforeach()

file(READ "${OUT}/benchmarks.md" markdown)
if(NOT markdown MATCHES "## Calibration \\(issue 5\\)" OR NOT markdown MATCHES "near_parallel")
  message(FATAL_ERROR "benchmarks.md lacks the calibration section:\n${markdown}")
endif()
string(FIND "${markdown}" "kept by the calibration command" found)
if(found EQUAL -1)
  message(FATAL_ERROR "benchmarks.md lost another command's section:\n${markdown}")
endif()

execute_process(COMMAND "${BENCH}" calibration --scenario nowhere
  RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE errors)
if(NOT status EQUAL 2 OR NOT errors MATCHES "--scenario = nowhere")
  message(FATAL_ERROR "an unknown scenario: exit ${status}, expected 2 with a one-line message:\n${errors}")
endif()
