ft_add_test(core_test SOURCES yaml_file_test.cpp DEPS ft_core)
