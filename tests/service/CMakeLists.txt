# fingertrackd as a service, with the real binaries (docs/service.md): the unit through
# systemd-analyze, the notify protocol through NOTIFY_SOCKET, clean shutdown on signals, and
# cmake --install. Plain /usr/bin/python3; the generated LCM types decode the logs.
find_program(FT_PYTHON3 python3 REQUIRED)
find_program(FT_SYSTEMD_ANALYZE systemd-analyze REQUIRED)
set(service_test ${FT_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/service_test.py)
set(service_env "TMPDIR=${FT_TEST_TMPDIR}" "PYTHONPATH=${FT_LCM_PYTHON_DIR}")

add_test(NAME service.unit_verifies
  COMMAND ${service_test} verify-unit --daemon $<TARGET_FILE:fingertrackd>
          --unit ${PROJECT_SOURCE_DIR}/config/fingertrackd.service)
add_test(NAME service.notify_ready_status_watchdog_while_frames_flow
  COMMAND ${service_test} notify --daemon $<TARGET_FILE:fingertrackd> --sim $<TARGET_FILE:fingertrack-sim>)
foreach(sig IN ITEMS TERM INT)
  add_test(NAME service.sig${sig}_exits_cleanly_with_complete_logs
    COMMAND ${service_test} signal --daemon $<TARGET_FILE:fingertrackd> --signal ${sig})
endforeach()
add_test(NAME service.cmake_install
  COMMAND ${service_test} install --daemon $<TARGET_FILE:fingertrackd> --build ${CMAKE_BINARY_DIR}
          --source ${PROJECT_SOURCE_DIR})
set_tests_properties(service.unit_verifies service.notify_ready_status_watchdog_while_frames_flow
  service.sigTERM_exits_cleanly_with_complete_logs service.sigINT_exits_cleanly_with_complete_logs
  service.cmake_install PROPERTIES TIMEOUT 300 ENVIRONMENT "${service_env}")
