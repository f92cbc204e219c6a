# Soak and publish-only (issue 8, hardening): the real fingertrackd on the sim source, publishing
# over udpm in a private network namespace that each script makes for itself (udpm_netns.py).
find_package(Python3 REQUIRED COMPONENTS Interpreter)

# 60 s of the sim source at 240 fps: no drops, RSS growth <= 1 MiB, latency p99 stable. Alone,
# because its latency figures are the daemon's on a quiet machine. The long run is documented in
# docs/reliability.md (soak.py --seconds 600).
add_test(NAME soak_short
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/soak.py
                 --daemon $<TARGET_FILE:fingertrackd> --types-dir ${FT_LCM_PYTHON_DIR} --seconds 60)
# No label: a real-time run of the release daemon, not a unit suite for the sanitizer stages.
set_tests_properties(soak_short PROPERTIES RUN_SERIAL TRUE TIMEOUT 300
                     ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")

add_test(NAME soak_publish_only
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/publish_only.py
                 --daemon $<TARGET_FILE:fingertrackd>)
set_tests_properties(soak_publish_only PROPERTIES TIMEOUT 120
                     ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
