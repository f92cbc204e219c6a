add_executable(fingertrack-sim main.cpp live.cpp realism.cpp serve.cpp)
target_link_libraries(fingertrack-sim PRIVATE ft_sim ft_pipeline ft_rig CLI11::CLI11 ft_warnings)
# Users render their own replays and run the simulated rig without a build tree.
install(TARGETS fingertrack-sim RUNTIME DESTINATION bin)
