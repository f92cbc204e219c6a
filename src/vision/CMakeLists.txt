ft_add_library(ft_vision SOURCES segmentation.cpp pair_segmenter.cpp static_mask.cpp
               DEPS ft_core Threads::Threads)
