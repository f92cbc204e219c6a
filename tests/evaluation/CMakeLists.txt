ft_add_test(accuracy_test SOURCES accuracy_test.cpp DEPS ft_evaluation)
