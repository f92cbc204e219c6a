# tests of ft_vision
ft_add_test(vision_segmentation_test SOURCES segmentation_test.cpp DEPS ft_vision)
ft_add_test(vision_static_mask_test SOURCES static_mask_test.cpp DEPS ft_vision)
