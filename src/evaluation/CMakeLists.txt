ft_add_library(ft_evaluation SOURCES accuracy.cpp DEPS ft_pipeline ft_sim)
