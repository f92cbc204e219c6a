ft_add_test(config_files_test SOURCES config_files_test.cpp DEPS ft_camera ft_model ft_daemon)
