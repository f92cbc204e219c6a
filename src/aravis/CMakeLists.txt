ft_add_library(ft_aravis
  SOURCES aravis_source.cpp frame_decoding.cpp gvcp_probe.cpp
  DEPS ft_capture ft_core PkgConfig::ARAVIS Threads::Threads)
