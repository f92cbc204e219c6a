ft_add_test(filter_test
  SOURCES jacobian_test.cpp filter_test.cpp robustness_test.cpp
  DEPS ft_filter)
