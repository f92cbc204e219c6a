ft_add_test(publish_test
  SOURCES messages_test.cpp pose_extrapolation_test.cpp lcm_publisher_test.cpp
          step_publisher_test.cpp
  DEPS ft_publish)
# Its own binary: it replaces malloc for the whole process.
ft_add_test(publish_allocation_test SOURCES allocation_test.cpp DEPS ft_publish)

# Used by the Python subscriber test: publishes sample poses and writes their bytes to a file.
add_executable(publish_sample_poses publish_sample_poses.cpp)
target_link_libraries(publish_sample_poses PRIVATE ft_publish GTest::gtest ft_warnings)
target_compile_definitions(publish_sample_poses PRIVATE FT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Reusable by the tests of later layers (daemon, e2e):
#   FT_NETNS_RUN   a command prefix that runs its arguments in a fresh network namespace with
#                  multicast on loopback (tests/publish/netns_run.sh);
#   FT_PYENV_PYTHON the venv's python with the PyPI lcm package, ready once a test declares
#                  FIXTURES_REQUIRED ft_pyenv;
#   FT_LCM_PYTHON_DIR (src/lcmtypes) the directory to put on PYTHONPATH for `import fingertrack`.
set(FT_NETNS_RUN "${CMAKE_CURRENT_SOURCE_DIR}/netns_run.sh" CACHE INTERNAL "")
# Debian's interpreter: the venv must be made by the python that python3-venv belongs to.
find_program(FT_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT FT_SYSTEM_PYTHON3)
  find_program(FT_SYSTEM_PYTHON3 NAMES python3 REQUIRED)
endif()
set(FT_PYENV_DIR "${CMAKE_BINARY_DIR}/pyenv")
set(FT_PYENV_PYTHON "${FT_PYENV_DIR}/bin/python" CACHE INTERNAL "")

add_test(NAME publish_pyenv_setup
         COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/setup_pyenv.sh ${FT_SYSTEM_PYTHON3} ${FT_PYENV_DIR})
set_tests_properties(publish_pyenv_setup PROPERTIES FIXTURES_SETUP ft_pyenv TIMEOUT 600)

add_test(NAME publish_python_subscriber
         COMMAND /bin/sh ${FT_NETNS_RUN} ${FT_PYENV_PYTHON}
                 ${CMAKE_CURRENT_SOURCE_DIR}/python_subscriber_test.py ${FT_LCM_PYTHON_DIR}
                 $<TARGET_FILE:publish_sample_poses> ${FT_TEST_TMPDIR})
set_tests_properties(publish_python_subscriber PROPERTIES FIXTURES_REQUIRED ft_pyenv TIMEOUT 120)

# Plain python3, no venv: the helper needs nothing but the generated types.
add_test(NAME publish_python_extrapolation
         COMMAND ${FT_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/pose_extrapolation_test.py
                 ${FT_LCM_PYTHON_DIR})
set_tests_properties(publish_python_extrapolation PROPERTIES TIMEOUT 60)

# Its own binary, outside the TSan build: its death tests cap the child's address space.
ft_add_test(publish_recorded_blobs_test SOURCES recorded_blobs_test.cpp DEPS ft_publish)
