ft_add_test(pipeline_test SOURCES reconstruction_test.cpp DEPS ft_pipeline)
