ft_add_library(ft_v4l2
  SOURCES v4l2_io.cpp v4l2_source.cpp grey_conversion.cpp
  DEPS ft_capture ft_core)
