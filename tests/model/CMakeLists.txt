ft_add_test(model_test SOURCES glove_test.cpp DEPS ft_model)
