add_executable(fingertrack-sim main.cpp live.cpp realism.cpp)
target_link_libraries(fingertrack-sim PRIVATE ft_sim ft_pipeline CLI11::CLI11 ft_warnings)
