# fingertrack-view (issue 6): the drawing against known geometry (the simulated rig), and the
# tool in a real X window under Xvfb on a daemon's replay, its screenshot checked against truth.
ft_add_test(viewer_test SOURCES view_test.cpp DEPS ft_viewer ft_sim)

# fingertrackd on a rendered chess replay, debug images on, over udpm in a private network
# namespace → fingertrack-view in a real X window (xvfb-run, Qt's xcb platform) → --screenshot,
# checked by viewer_e2e_check against the replay's truth.
add_executable(viewer_e2e_check viewer_e2e_check.cpp)
target_link_libraries(viewer_e2e_check PRIVATE ft_viewer opencv_imgcodecs ft_warnings)

set(viewer_e2e_replay "${FT_TEST_TMPDIR}/viewer_e2e_replay")
add_test(NAME viewer_e2e_render
         COMMAND $<TARGET_FILE:fingertrack-sim> render --scenario chess --frames 90 --out ${viewer_e2e_replay})
add_test(NAME viewer_e2e_remove_replay COMMAND ${CMAKE_COMMAND} -E rm -rf ${viewer_e2e_replay})
set_tests_properties(viewer_e2e_render PROPERTIES FIXTURES_SETUP viewer_e2e_replay TIMEOUT 300)
set_tests_properties(viewer_e2e_remove_replay PROPERTIES FIXTURES_CLEANUP viewer_e2e_replay)
add_test(NAME viewer_e2e_xvfb
         COMMAND /bin/sh ${FT_NETNS_RUN} /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/viewer_e2e_run.sh
                 $<TARGET_FILE:fingertrackd> $<TARGET_FILE:fingertrack-view> $<TARGET_FILE:viewer_e2e_check>
                 ${viewer_e2e_replay} ${FT_TEST_TMPDIR})
set_tests_properties(viewer_e2e_xvfb PROPERTIES
  FIXTURES_REQUIRED viewer_e2e_replay TIMEOUT 300 ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
