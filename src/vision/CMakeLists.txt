ft_add_library(ft_vision SOURCES segmentation.cpp DEPS ft_core)
