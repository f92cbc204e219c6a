# Command-line tools link the libraries; no library links a tool.
add_subdirectory(bench)
add_subdirectory(sim)
add_subdirectory(daemon)
# fingertrack-calibrate (issue 5), once it exists.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/calibrate/CMakeLists.txt")
  add_subdirectory(calibrate)
endif()
