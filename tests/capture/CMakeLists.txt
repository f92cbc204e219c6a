ft_add_test(capture_test
  SOURCES clock_mapper_test.cpp stereo_pairer_test.cpp bounded_queue_test.cpp
  DEPS ft_capture)
