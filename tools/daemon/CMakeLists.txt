add_executable(fingertrackd main.cpp)
target_link_libraries(fingertrackd PRIVATE ft_daemon CLI11::CLI11 spdlog::spdlog ft_warnings)
install(TARGETS fingertrackd RUNTIME DESTINATION bin)
