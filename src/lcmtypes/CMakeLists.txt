# The LCM message types (docs/lcm.md). lcm-gen runs at build time into the build tree, for C++
# (ft_lcmtypes, header-only), C, Python and Java; all of them are installed for subscribers.
include(GNUInstallDirs)

set(ft_lcm_types pose_t grab_event_t status_t blob_t camera_blobs_t blobs_t debug_image_t)
set(ft_lcm_sources "")
foreach(type IN LISTS ft_lcm_types)
  list(APPEND ft_lcm_sources "${CMAKE_CURRENT_SOURCE_DIR}/${type}.lcm")
endforeach()

set(FT_LCM_GEN_DIR "${CMAKE_CURRENT_BINARY_DIR}/generated")
set(gen_cpp "${FT_LCM_GEN_DIR}/cpp")
set(gen_c "${FT_LCM_GEN_DIR}/c")
set(gen_java "${FT_LCM_GEN_DIR}/java")
# The Python package directory: generated types plus the client helper, importable as
# `fingertrack` with this directory on PYTHONPATH (tests/publish use it so).
set(FT_LCM_PYTHON_DIR "${FT_LCM_GEN_DIR}/python" CACHE INTERNAL "")

set(cpp_headers "")
set(c_headers "")
set(c_sources "")
set(py_modules "${FT_LCM_PYTHON_DIR}/fingertrack/__init__.py"
  "${FT_LCM_PYTHON_DIR}/fingertrack/pose_extrapolation.py")
set(java_sources "")
foreach(type IN LISTS ft_lcm_types)
  list(APPEND cpp_headers "${gen_cpp}/fingertrack/${type}.hpp")
  list(APPEND c_headers "${gen_c}/fingertrack_${type}.h")
  list(APPEND c_sources "${gen_c}/fingertrack_${type}.c")
  list(APPEND py_modules "${FT_LCM_PYTHON_DIR}/fingertrack/${type}.py")
  list(APPEND java_sources "${gen_java}/fingertrack/${type}.java")
endforeach()

# lcm-gen appends to an existing Python __init__.py, so every run starts from empty directories.
add_custom_command(
  OUTPUT ${cpp_headers} ${c_headers} ${c_sources} ${py_modules} ${java_sources}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${gen_cpp} ${gen_c} ${FT_LCM_PYTHON_DIR} ${gen_java}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_cpp} ${gen_c} ${FT_LCM_PYTHON_DIR} ${gen_java}
  COMMAND ${LCM_GEN} --cpp --cpp-std c++11 --cpp-hpath ${gen_cpp}
          --c --c-cpath ${gen_c} --c-hpath ${gen_c}
          --python --ppath ${FT_LCM_PYTHON_DIR}
          --java --jpath ${gen_java}
          ${ft_lcm_sources}
  COMMAND ${CMAKE_COMMAND} -DDIR=${FT_LCM_PYTHON_DIR}/fingertrack
          -P ${CMAKE_CURRENT_SOURCE_DIR}/fix_python3.cmake
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/python/pose_extrapolation.py
          ${FT_LCM_PYTHON_DIR}/fingertrack/pose_extrapolation.py
  DEPENDS ${ft_lcm_sources} ${CMAKE_CURRENT_SOURCE_DIR}/python/pose_extrapolation.py
          ${CMAKE_CURRENT_SOURCE_DIR}/fix_python3.cmake
  COMMENT "lcm-gen: fingertrack LCM types (C++, C, Python, Java)"
  VERBATIM)
add_custom_target(ft_lcmtypes_generate ALL
  DEPENDS ${cpp_headers} ${c_headers} ${c_sources} ${py_modules} ${java_sources})

# C++: #include "fingertrack/pose_t.hpp". System include, because generated code is not held to
# the project's warnings.
add_library(ft_lcmtypes INTERFACE)
add_dependencies(ft_lcmtypes ft_lcmtypes_generate)
target_include_directories(ft_lcmtypes SYSTEM INTERFACE ${gen_cpp})
target_link_libraries(ft_lcmtypes INTERFACE PkgConfig::LCM)

# C: compiled here only to prove the generated sources build; users compile the installed ones.
add_library(ft_lcmtypes_c STATIC ${c_sources})
target_include_directories(ft_lcmtypes_c SYSTEM PUBLIC ${gen_c})
target_link_libraries(ft_lcmtypes_c PUBLIC PkgConfig::LCM)

install(FILES ${cpp_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fingertrack)
install(FILES ${c_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/fingertrack/c)
install(FILES ${c_sources} DESTINATION ${CMAKE_INSTALL_DATADIR}/fingertrack/c)
install(FILES ${ft_lcm_sources} DESTINATION ${CMAKE_INSTALL_DATADIR}/fingertrack/lcmtypes)
install(FILES ${py_modules} DESTINATION ${CMAKE_INSTALL_DATADIR}/fingertrack/python/fingertrack)
install(FILES ${java_sources} DESTINATION ${CMAKE_INSTALL_DATADIR}/fingertrack/java/fingertrack)

# Java: a jar when a JDK and Debian's liblcm-java are there (default-jdk-headless provides javac).
set(FT_LCM_JAR /usr/share/java/lcm.jar)
find_package(Java COMPONENTS Development QUIET)
if(Java_FOUND AND EXISTS ${FT_LCM_JAR})
  include(UseJava)
  add_jar(ft_lcmtypes_java SOURCES ${java_sources} INCLUDE_JARS ${FT_LCM_JAR}
          OUTPUT_NAME fingertrack-lcmtypes)
  add_dependencies(ft_lcmtypes_java ft_lcmtypes_generate)
  install_jar(ft_lcmtypes_java DESTINATION ${CMAKE_INSTALL_DATADIR}/java)
else()
  message(STATUS "lcmtypes: no javac or ${FT_LCM_JAR}; Java sources are installed without a jar")
endif()
