# Installs config/fingertrackd.service with the paths of the actual install prefix (run by
# `cmake --install`, so `--prefix` and DESTDIR are honoured). The unit in the source tree is
# written for /usr/local; FT_UNIT_SOURCE, FT_UNIT_STAGING and the FT_*DIR install directories
# (relative to the prefix, or absolute) are set by tools/daemon/CMakeLists.txt.
function(ft_full_install_dir out dir)
  if(IS_ABSOLUTE "${dir}")
    set(${out} "${dir}" PARENT_SCOPE)
  else()
    set(${out} "${CMAKE_INSTALL_PREFIX}/${dir}" PARENT_SCOPE)
  endif()
endfunction()

ft_full_install_dir(bin_dir "${FT_BINDIR}")
ft_full_install_dir(config_dir "${FT_SYSCONFDIR}")
ft_full_install_dir(doc_dir "${FT_DOCDIR}")
ft_full_install_dir(unit_dir "${FT_UNITDIR}")

file(READ "${FT_UNIT_SOURCE}" unit)
string(REPLACE "/usr/local/bin/" "${bin_dir}/" unit "${unit}")
string(REPLACE "/usr/local/etc/" "${config_dir}/" unit "${unit}")
string(REPLACE "/usr/local/share/doc/fingertrack/" "${doc_dir}/" unit "${unit}")
if(unit MATCHES "/usr/local/" AND NOT CMAKE_INSTALL_PREFIX STREQUAL "/usr/local")
  message(FATAL_ERROR "${FT_UNIT_SOURCE}: a /usr/local path this script does not rewrite")
endif()
file(WRITE "${FT_UNIT_STAGING}/fingertrackd.service" "${unit}")
file(INSTALL "${FT_UNIT_STAGING}/fingertrackd.service" DESTINATION "${unit_dir}")
