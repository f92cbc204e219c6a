ft_add_library(ft_sim
  SOURCES sim_rig.cpp scenario.cpp motion.cpp blob_profile.cpp background.cpp simulator.cpp
          replay_writer.cpp
  DEPS ft_camera ft_model opencv_imgcodecs opencv_imgproc)
# The background loop touches every pixel of every rendered image; let the compiler vectorise it
# whatever the build type.
set_source_files_properties(background.cpp PROPERTIES COMPILE_OPTIONS "-O3")
