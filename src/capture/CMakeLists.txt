ft_add_library(ft_capture
  SOURCES frame_source.cpp
  DEPS ft_core Threads::Threads)
