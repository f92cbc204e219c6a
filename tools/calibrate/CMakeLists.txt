add_executable(fingertrack-calibrate main.cpp)
target_link_libraries(fingertrack-calibrate PRIVATE ft_calibration CLI11::CLI11 ft_warnings)
install(TARGETS fingertrack-calibrate RUNTIME DESTINATION bin)
