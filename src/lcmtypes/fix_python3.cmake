# lcm-gen 1.3.1 (Debian 12) decodes boolean arrays to `map(bool, ...)`, a one-shot iterator in
# Python 3 (a decoded pose_t could not be re-encoded or indexed); later LCM releases emit a list.
# Run as: cmake -DDIR=<generated python package> -P fix_python3.cmake
file(GLOB modules "${DIR}/*.py")
foreach(module IN LISTS modules)
  file(READ "${module}" text)
  string(REGEX REPLACE "= map\\(bool, ([^\n]*)\\)\n" "= list(map(bool, \\1))\n" fixed "${text}")
  if(NOT fixed STREQUAL text)
    file(WRITE "${module}" "${fixed}")
  endif()
endforeach()
