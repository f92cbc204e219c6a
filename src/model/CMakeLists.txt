ft_add_library(ft_model SOURCES glove.cpp DEPS ft_core)
