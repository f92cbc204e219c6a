ft_add_library(ft_pipeline SOURCES reconstruction.cpp DEPS ft_vision ft_matching)
