ft_add_test(pipeline_test SOURCES reconstruction_test.cpp tracker_test.cpp DEPS ft_pipeline ft_sim)
