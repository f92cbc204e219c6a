# The device model is test code: a V4l2Io for the backend tests and, inside the LD_PRELOAD shim,
# a device for the real v4l2-ctl.
add_library(ft_v4l2_model STATIC device_model.cpp)
target_include_directories(ft_v4l2_model PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(ft_v4l2_model PRIVATE ft_warnings)

# Preloaded into an uninstrumented v4l2-ctl, the shim must not need a sanitizer runtime, so it
# compiles its own copy of the model without one (the asan preset instruments everything else).
add_library(ftmodel_preload SHARED ftmodel_preload.cpp device_model.cpp)
target_include_directories(ftmodel_preload PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_compile_options(ftmodel_preload PRIVATE -fno-sanitize=all)
target_link_options(ftmodel_preload PRIVATE -fno-sanitize=all)
target_link_libraries(ftmodel_preload PRIVATE ft_warnings ${CMAKE_DL_LIBS})

find_program(V4L2_CTL v4l2-ctl REQUIRED)
ft_add_test(v4l2_test SOURCES v4l2_source_test.cpp v4l2_ctl_test.cpp v4l2_allocation_test.cpp DEPS ft_v4l2 ft_v4l2_model)
add_dependencies(v4l2_test ftmodel_preload)
target_compile_definitions(v4l2_test PRIVATE
  FTMODEL_PRELOAD="$<TARGET_FILE:ftmodel_preload>" V4L2_CTL="${V4L2_CTL}")
