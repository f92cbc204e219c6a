add_executable(fingertrack-bench fingertrack-bench.cpp benchmarks_doc.cpp latency.cpp calibration_bench.cpp perf.cpp
  rig_bench.cpp)
target_link_libraries(fingertrack-bench PRIVATE ft_evaluation ft_daemon CLI11::CLI11 ft_warnings)
target_link_libraries(fingertrack-bench PRIVATE ft_calibration)
target_link_libraries(fingertrack-bench PRIVATE ft_rig)
target_link_libraries(fingertrack-bench PRIVATE opencv_imgproc)

if(FT_BUILD_TESTS)
  # A smoke test of the latency benchmark's plumbing (real daemon, real udpm in a private
  # network namespace, subscriber): keys present, sets tracked and poses received. No timing
  # is asserted; the numbers come from `fingertrack-bench latency` itself.
  add_test(NAME bench_latency_smoke
    COMMAND ${CMAKE_COMMAND}
      -DBENCH=$<TARGET_FILE:fingertrack-bench>
      -DOUT=${CMAKE_CURRENT_BINARY_DIR}/latency_smoke
      -P ${CMAKE_CURRENT_SOURCE_DIR}/latency_smoke.cmake)
  # The same for `fingertrack-bench perf`: keys present and finite, tables filled, no timing asserted.
  add_test(NAME bench_perf_smoke
    COMMAND ${CMAKE_COMMAND}
      -DBENCH=$<TARGET_FILE:fingertrack-bench>
      -DOUT=${CMAKE_CURRENT_BINARY_DIR}/perf_smoke
      -P ${CMAKE_CURRENT_SOURCE_DIR}/perf_smoke.cmake)
  # The same for `fingertrack-bench calibration`: every figure per scenario; goals are asserted by
  # tests/calibration.
  add_test(NAME bench_calibration_smoke
    COMMAND ${CMAKE_COMMAND}
      -DBENCH=$<TARGET_FILE:fingertrack-bench>
      -DOUT=${CMAKE_CURRENT_BINARY_DIR}/calibration_smoke
      -P ${CMAKE_CURRENT_SOURCE_DIR}/calibration_smoke.cmake)
endif()

# Users benchmark the tracker on their own replays without a build tree.
install(TARGETS fingertrack-bench RUNTIME DESTINATION bin)
