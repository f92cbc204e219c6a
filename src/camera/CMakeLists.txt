ft_add_library(ft_camera SOURCES camera_model.cpp rig.cpp DEPS ft_core)
