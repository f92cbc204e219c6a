# Tests on real images recorded by others (tests/data/lowcostmocap_ir_3cam_singlemarker).
add_library(ft_realdata_lowcostmocap STATIC lowcostmocap_reference.cpp)
target_link_libraries(ft_realdata_lowcostmocap PUBLIC ft_camera opencv_core PRIVATE ft_warnings)
target_include_directories(ft_realdata_lowcostmocap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(ft_realdata_lowcostmocap PRIVATE
  FT_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")

# Not a test: rewrites calibration_cam01.yaml from the reference JSON (kept for provenance).
add_executable(lowcostmocap_convert_calibration convert_calibration.cpp)
target_link_libraries(lowcostmocap_convert_calibration PRIVATE ft_realdata_lowcostmocap ft_warnings)

ft_add_test(realdata_lowcostmocap_test SOURCES lowcostmocap_test.cpp
  DEPS ft_realdata_lowcostmocap ft_vision ft_stereo opencv_imgcodecs)
