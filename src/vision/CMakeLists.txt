ft_add_library(ft_vision SOURCES segmentation.cpp static_mask.cpp DEPS ft_core)
