ft_add_test(daemon_test SOURCES daemon_test.cpp daemon_faults_test.cpp DEPS ft_daemon)
