# tests of ft_vision
ft_add_test(vision_segmentation_test SOURCES segmentation_test.cpp DEPS ft_vision)
ft_add_test(vision_segmentation_kernels_test SOURCES segmentation_kernels_test.cpp
            DEPS ft_vision ft_sim)
# Its own binary: it replaces malloc for the whole process.
ft_add_test(vision_segmentation_allocation_test SOURCES segmentation_allocation_test.cpp
            DEPS ft_vision ft_sim)
ft_add_test(vision_pair_segmenter_test SOURCES pair_segmenter_test.cpp DEPS ft_vision)
ft_add_test(vision_static_mask_test SOURCES static_mask_test.cpp DEPS ft_vision)
