add_executable(fingertrack-calibrate main.cpp blobs_log.cpp)
# ft_daemon opens the sources exactly as fingertrackd does; publish writes the blobs: log.
target_link_libraries(fingertrack-calibrate PRIVATE ft_calibration ft_daemon CLI11::CLI11 ft_warnings)
install(TARGETS fingertrack-calibrate RUNTIME DESTINATION bin)

if(FT_BUILD_TESTS)
  add_test(NAME calibrate_smoke
    COMMAND ${CMAKE_COMMAND}
      -DTOOL=$<TARGET_FILE:fingertrack-calibrate>
      -DOUT=${CMAKE_CURRENT_BINARY_DIR}/calibrate_smoke
      -DDAEMON=$<TARGET_FILE:fingertrackd>
      -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_smoke.cmake)
endif()
