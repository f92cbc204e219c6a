ft_add_library(ft_sources
  SOURCES frame_set_source.cpp sim_source.cpp replay_source.cpp
  DEPS ft_capture ft_sim opencv_imgcodecs)
