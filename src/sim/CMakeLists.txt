ft_add_library(ft_sim
  SOURCES sim_rig.cpp scenario.cpp motion.cpp blob_profile.cpp simulator.cpp replay_writer.cpp
  DEPS ft_camera ft_model opencv_imgcodecs opencv_imgproc)
