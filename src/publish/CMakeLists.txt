ft_add_library(ft_publish
  SOURCES messages.cpp lcm_publisher.cpp
  DEPS ft_pipeline ft_capture ft_lcmtypes PkgConfig::LCM Threads::Threads)
