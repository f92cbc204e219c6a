add_executable(fingertrack-bench fingertrack-bench.cpp)
target_link_libraries(fingertrack-bench PRIVATE ft_evaluation CLI11::CLI11 ft_warnings)
