ft_add_library(ft_calibration SOURCES points_file.cpp self_calibration.cpp wave_simulation.cpp
  ball_capture.cpp ball_simulation.cpp glove_fitting.cpp calibration_scenario.cpp
  DEPS ft_stereo ft_sim Ceres::ceres opencv_calib3d)
# Live capture, coverage, report and table frame (issue 5).
target_sources(ft_calibration PRIVATE capture.cpp coverage.cpp report.cpp table_frame.cpp)
target_link_libraries(ft_calibration PUBLIC ft_capture ft_vision opencv_imgproc opencv_imgcodecs)
