include(GoogleTest)

set(FT_TEST_TMPDIR "${CMAKE_BINARY_DIR}/test-tmp")
file(MAKE_DIRECTORY "${FT_TEST_TMPDIR}")

# The test binaries whose code runs several threads of the project's own: the `tsan` preset
# builds exactly these and runs their tests (label `threads`) under ThreadSanitizer, with the
# suppressions of tests/tsan.supp (the preset sets TSAN_OPTIONS).
set(FT_THREADED_TESTS capture_test publish_test daemon_test sources_test vision_pair_segmenter_test)
add_custom_target(threaded_tests)

# ft_add_test(NAME SOURCES ... DEPS ...): one GoogleTest binary, each TEST a CTest test.
function(ft_add_test name)
  cmake_parse_arguments(arg "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_DEPS} GTest::gtest GTest::gtest_main ft_warnings)
  target_compile_definitions(${name} PRIVATE
    FT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FT_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
  # One label each (a list would need escaping through gtest_discover_tests): `threads` or `unit`.
  set(label unit)
  if(name IN_LIST FT_THREADED_TESTS)
    set(label threads)
    add_dependencies(threaded_tests ${name})
  endif()
  # Temporary files of the tests stay inside the build tree, not in the machine's /tmp.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT 600 LABELS ${label}
               ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
endfunction()

add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
         -P ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.cmake)

add_subdirectory(core)
add_subdirectory(camera)
add_subdirectory(model)
add_subdirectory(vision)
add_subdirectory(stereo)
add_subdirectory(matching)
add_subdirectory(pipeline)
add_subdirectory(sim)
add_subdirectory(evaluation)
add_subdirectory(config)
add_subdirectory(realdata)
add_subdirectory(filter)
add_subdirectory(gesture)
foreach(layer IN ITEMS capture v4l2 aravis sources publish daemon e2e_lcm e2e_cameras service calibration
                     rig chess viewer e2e_rig bad_input fuzz soak)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt")
    add_subdirectory(${layer})
  endif()
endforeach()
