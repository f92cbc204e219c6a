include(GNUInstallDirs)

add_executable(fingertrackd main.cpp)
target_link_libraries(fingertrackd PRIVATE ft_daemon CLI11::CLI11 spdlog::spdlog ft_warnings)
install(TARGETS fingertrackd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The systemd unit (docs/service.md), its paths rewritten for the prefix at install time.
set(FT_SYSTEMD_UNITDIR "lib/systemd/system" CACHE STRING
    "where the fingertrackd unit is installed (relative to the prefix, or absolute)")
install(CODE "
  set(FT_UNIT_SOURCE \"${PROJECT_SOURCE_DIR}/config/fingertrackd.service\")
  set(FT_UNIT_STAGING \"${CMAKE_CURRENT_BINARY_DIR}\")
  set(FT_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(FT_SYSCONFDIR \"${CMAKE_INSTALL_SYSCONFDIR}\")
  set(FT_DOCDIR \"${CMAKE_INSTALL_DOCDIR}\")
  set(FT_UNITDIR \"${FT_SYSTEMD_UNITDIR}\")")
install(SCRIPT install_unit.cmake)
install(FILES ${PROJECT_SOURCE_DIR}/docs/service.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
