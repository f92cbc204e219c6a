ft_add_library(ft_capture
  SOURCES frame_source.cpp clock_mapper.cpp frame_pool.cpp stereo_pairer.cpp
  DEPS ft_core Threads::Threads)
