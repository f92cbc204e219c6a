ft_add_library(ft_gesture SOURCES grab_detector.cpp DEPS ft_core)
