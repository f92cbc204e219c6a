# Command-line tools link the libraries; no library links a tool.
add_subdirectory(bench)
add_subdirectory(sim)
add_subdirectory(daemon)
# fingertrack-calibrate (issue 5), fingertrack-chess and fingertrack-view (issue 6), once they exist.
foreach(tool IN ITEMS calibrate chess view)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt")
    add_subdirectory(${tool})
  endif()
endforeach()
