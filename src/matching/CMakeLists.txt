ft_add_library(ft_matching SOURCES chain_matcher.cpp DEPS ft_stereo ft_model)
