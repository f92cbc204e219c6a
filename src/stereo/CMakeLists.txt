ft_add_library(ft_stereo SOURCES epipolar.cpp DEPS ft_camera)
