ft_add_test(gesture_test SOURCES grab_detector_test.cpp DEPS ft_gesture)
