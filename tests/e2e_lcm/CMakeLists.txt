# fingertrackd end to end over LCM (issue 4, "What it must show", first bullet): a rendered chess
# replay, published by fingertrackd in real time over udpm multicast in a private network
# namespace to a C++ subscriber, a Python subscriber (PyPI lcm) and lcm-logger, then played back
# by lcm-logplayer (e2e_lcm_run.sh describes the steps). Needs the daemon and publish tests'
# FT_NETNS_RUN, FT_PYENV_PYTHON (fixture ft_pyenv) and FT_LCM_PYTHON_DIR.

# Started by the script, not a ctest test of its own (it needs the running daemon).
add_executable(e2e_lcm_subscriber lcm_subscriber_test.cpp)
target_link_libraries(e2e_lcm_subscriber PRIVATE ft_daemon GTest::gtest GTest::gtest_main ft_warnings)
target_include_directories(e2e_lcm_subscriber PRIVATE ${PROJECT_SOURCE_DIR}/tests/publish)
target_compile_definitions(e2e_lcm_subscriber PRIVATE FT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# 240 frames: 2 s of chess at 120 fps, from the first approach on.
set(e2e_lcm_replay "${FT_TEST_TMPDIR}/e2e_lcm_replay")
add_test(NAME e2e_lcm_render
         COMMAND $<TARGET_FILE:fingertrack-sim> render --scenario chess --frames 240 --out ${e2e_lcm_replay})
add_test(NAME e2e_lcm_remove_replay COMMAND ${CMAKE_COMMAND} -E rm -rf ${e2e_lcm_replay})
set_tests_properties(e2e_lcm_render PROPERTIES FIXTURES_SETUP e2e_lcm_replay TIMEOUT 300)
set_tests_properties(e2e_lcm_remove_replay PROPERTIES FIXTURES_CLEANUP e2e_lcm_replay)

add_test(NAME e2e_lcm_udpm
         COMMAND /bin/sh ${FT_NETNS_RUN} /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/e2e_lcm_run.sh
                 $<TARGET_FILE:fingertrackd> $<TARGET_FILE:e2e_lcm_subscriber> ${FT_PYENV_PYTHON}
                 ${CMAKE_CURRENT_SOURCE_DIR}/e2e_lcm.py ${FT_LCM_PYTHON_DIR} ${e2e_lcm_replay}
                 ${FT_TEST_TMPDIR})
set_tests_properties(e2e_lcm_udpm PROPERTIES
  FIXTURES_REQUIRED "e2e_lcm_replay;ft_pyenv" TIMEOUT 300 ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
