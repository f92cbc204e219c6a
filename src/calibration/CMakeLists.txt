ft_add_library(ft_calibration SOURCES points_file.cpp self_calibration.cpp wave_simulation.cpp
  DEPS ft_stereo ft_sim Ceres::ceres opencv_calib3d)
