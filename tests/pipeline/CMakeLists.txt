ft_add_test(pipeline_test SOURCES reconstruction_test.cpp tracker_test.cpp DEPS ft_pipeline ft_sim)
# Its own binary: it replaces malloc for the whole process.
ft_add_test(pipeline_tracker_allocation_test SOURCES tracker_allocation_test.cpp DEPS ft_pipeline ft_sim)
