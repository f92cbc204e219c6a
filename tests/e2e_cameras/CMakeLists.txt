# The real fingertrackd against live sources (docs in the test file's header):
#  - two arv-fake-gv-camera-0.8 processes (aravis-tools) in the test's own network namespace;
#  - the V4L2 device model, served to the daemon by tests/v4l2's LD_PRELOAD shim, with
#    dqbuf_enodev_preload stacked in front of it to unplug every device.
# Every test runs under tests/publish/netns_run.sh (root): the target's emulator is the wrapper,
# which gtest_discover_tests uses for listing and for each test.

# Like the model's shim: loaded into the daemon, so no sanitizer runtime of its own.
add_library(ft_e2e_dqbuf_enodev_preload SHARED dqbuf_enodev_preload.cpp)
target_compile_options(ft_e2e_dqbuf_enodev_preload PRIVATE -fno-sanitize=all)
target_link_options(ft_e2e_dqbuf_enodev_preload PRIVATE -fno-sanitize=all)
target_link_libraries(ft_e2e_dqbuf_enodev_preload PRIVATE ft_warnings ${CMAKE_DL_LIBS})

find_program(ARV_FAKE_GV_CAMERA arv-fake-gv-camera-0.8 REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR /bin/sh ${FT_NETNS_RUN})
ft_add_test(e2e_cameras_test SOURCES e2e_cameras_test.cpp DEPS ft_daemon ft_aravis ft_sim)
add_dependencies(e2e_cameras_test fingertrackd ftmodel_preload ft_e2e_dqbuf_enodev_preload)
target_compile_definitions(e2e_cameras_test PRIVATE
  FINGERTRACKD="$<TARGET_FILE:fingertrackd>" ARV_FAKE_GV_CAMERA="${ARV_FAKE_GV_CAMERA}"
  FTMODEL_PRELOAD="$<TARGET_FILE:ftmodel_preload>"
  DQBUF_ENODEV_PRELOAD="$<TARGET_FILE:ft_e2e_dqbuf_enodev_preload>")
