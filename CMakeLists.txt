cmake_minimum_required(VERSION 3.25)
project(fingertrack VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FT_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(FT_BUILD_TESTS "Build the test suite" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
find_package(Ceres REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian ships no CMake config for LCM, Aravis or libsystemd.
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_program(LCM_GEN lcm-gen REQUIRED)

# Rebuilds in several build trees of one checkout share objects when ccache is there; CI does
# not need it.
find_program(FT_CCACHE ccache)
if(FT_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${FT_CCACHE}")
  set(CMAKE_C_COMPILER_LAUNCHER "${FT_CCACHE}")
endif()

# Every project target gets the same warnings; third-party headers are system includes.
add_library(ft_warnings INTERFACE)
target_compile_options(ft_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual)
if(FT_WERROR)
  target_compile_options(ft_warnings INTERFACE -Werror)
endif()

# ft_add_library(NAME SOURCES ... DEPS ...): one library per layer. A layer may depend only on
# the layers below it (core → camera, model → vision, stereo → matching → pipeline → sim);
# tests/layering_test.cmake checks the includes against the same order.
function(ft_add_library name)
  cmake_parse_arguments(arg "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${arg_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${arg_DEPS} PRIVATE ft_warnings)
endfunction()

# Before the tools, whose smoke tests register with CTest too.
if(FT_BUILD_TESTS)
  enable_testing()
endif()
add_subdirectory(src)
add_subdirectory(tools)
if(FT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

# ---- install: public headers and configuration (binaries, LCM types and the systemd unit are
# installed by their own directories; docs/service.md lists what goes where) ----
include(GNUInstallDirs)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/fingertrack DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp")
install(FILES ${PROJECT_SOURCE_DIR}/config/fingertrackd.yaml ${PROJECT_SOURCE_DIR}/config/glove.yaml
        DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/fingertrack)
# ---- end of install ----
