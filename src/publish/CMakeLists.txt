ft_add_library(ft_publish
  SOURCES messages.cpp lcm_publisher.cpp step_publisher.cpp recorded_blobs.cpp
  DEPS ft_pipeline ft_capture ft_lcmtypes PkgConfig::LCM Threads::Threads)

# The client helper is for subscribers too: it needs only the installed pose_t.hpp.
include(GNUInstallDirs)
install(FILES ${PROJECT_SOURCE_DIR}/include/fingertrack/publish/pose_extrapolation.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fingertrack/publish)
