ft_add_library(ft_rig
  SOURCES virtual_rig.cpp
  DEPS ft_sim ft_core PkgConfig::ARAVIS Threads::Threads)
