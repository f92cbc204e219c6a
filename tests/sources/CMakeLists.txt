ft_add_test(sources_test SOURCES sources_test.cpp DEPS ft_sources)
