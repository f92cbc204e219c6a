ft_add_library(ft_pipeline SOURCES reconstruction.cpp tracker.cpp DEPS ft_vision ft_matching ft_filter ft_gesture)
