ft_add_library(ft_daemon
  SOURCES config.cpp daemon.cpp private_netns.cpp service_notifier.cpp
  DEPS ft_sources ft_aravis ft_v4l2 ft_pipeline ft_publish PkgConfig::SYSTEMD PkgConfig::LCM spdlog::spdlog)
