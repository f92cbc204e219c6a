add_executable(fingertrack-sim main.cpp realism.cpp)
target_link_libraries(fingertrack-sim PRIVATE ft_sim CLI11::CLI11 ft_warnings)
