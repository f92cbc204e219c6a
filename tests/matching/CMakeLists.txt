# tests of ft_matching
ft_add_test(matching_test SOURCES chain_matcher_test.cpp DEPS ft_matching)
