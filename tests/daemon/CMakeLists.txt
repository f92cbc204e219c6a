ft_add_test(daemon_test SOURCES daemon_test.cpp DEPS ft_daemon)
