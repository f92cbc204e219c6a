# tests of ft_stereo
ft_add_test(stereo_test SOURCES epipolar_test.cpp stereo_candidates_test.cpp DEPS ft_stereo)
