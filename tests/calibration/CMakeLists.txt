# tests of ft_calibration
ft_add_test(calibration_test SOURCES points_file_test.cpp projection_test.cpp self_calibration_test.cpp
  known_distance_test.cpp glove_fitting_test.cpp
  DEPS ft_calibration)
