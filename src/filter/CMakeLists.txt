ft_add_library(ft_filter
  SOURCES state.cpp process_model.cpp measurement_models.cpp ekf_update.cpp finger_filter.cpp
  DEPS ft_camera ft_model)
