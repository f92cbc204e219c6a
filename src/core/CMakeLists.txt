ft_add_library(ft_core
  SOURCES input_error.cpp validation.cpp yaml_file.cpp
  DEPS Eigen3::Eigen opencv_core)
