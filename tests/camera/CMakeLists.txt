ft_add_test(camera_test SOURCES camera_model_test.cpp rig_test.cpp DEPS ft_camera opencv_calib3d)
