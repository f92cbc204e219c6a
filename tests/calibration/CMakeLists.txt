# tests of ft_calibration
ft_add_test(calibration_test SOURCES points_file_test.cpp projection_test.cpp self_calibration_test.cpp
  known_distance_test.cpp glove_fitting_test.cpp
  DEPS ft_calibration)
# Capture, coverage, report and table frame (issue 5).
ft_add_test(calibration_capture_test
  SOURCES capture_test.cpp coverage_test.cpp report_test.cpp table_frame_test.cpp
  DEPS ft_calibration ft_sources)
