# The virtual rig end to end (issue 6, "What it must show", first and third bullets):
# fingertrack-sim serve → fingertrackd --source aravis:… → udpm → the Python subscriber (the
# ft_pyenv venv and generated types of tests/publish) and fingertrack-chess, in a private
# network namespace; then with 1 % packet loss. e2e_rig_run.sh describes the steps.
add_executable(e2e_rig_reference reference_rmse.cpp)
target_link_libraries(e2e_rig_reference PRIVATE ft_rig ft_pipeline ft_warnings)

# fingertrack-chess (tools/chess) and its move plan (tests/chess), when they are part of the build.
set(e2e_rig_chess none)
set(e2e_rig_plan none)
if(TARGET fingertrack-chess AND TARGET chess_e2e_plan)
  set(e2e_rig_chess $<TARGET_FILE:fingertrack-chess>)
  set(e2e_rig_plan $<TARGET_FILE:chess_e2e_plan>)
endif()
# Pairing, every pose against the truth, the chess moves, packet loss (the chess part is skipped,
# loudly, in a build without fingertrack-chess). The served cameras share one clock and the
# daemon pairs by it (pipeline.pair_clock: device in the fingertrackd.yaml serve writes): pairing
# by each camera's host mapping failed on loaded machines, where the two fake cameras' mappings
# ended up more than the tolerance apart.
add_test(NAME e2e_rig_udpm
         COMMAND /bin/sh ${FT_NETNS_RUN} /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/e2e_rig_run.sh
                 $<TARGET_FILE:fingertrack-sim> $<TARGET_FILE:fingertrackd> $<TARGET_FILE:e2e_rig_reference>
                 ${FT_PYENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/e2e_rig.py ${FT_LCM_PYTHON_DIR}
                 ${e2e_rig_chess} ${e2e_rig_plan} ${FT_TEST_TMPDIR})
# Two cameras served in real time at 100 fps need the machine's cores as a real rig has its own:
# alone, not beside another test.
set_tests_properties(e2e_rig_udpm PROPERTIES RUN_SERIAL TRUE
  FIXTURES_REQUIRED ft_pyenv TIMEOUT 300 ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
