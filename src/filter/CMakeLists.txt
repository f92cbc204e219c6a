ft_add_library(ft_filter
  SOURCES state.cpp process_model.cpp measurement_models.cpp ekf_update.cpp finger_filter.cpp
  DEPS ft_camera ft_model)
# The EKF step is dominated by small dense products that GCC vectorises and unrolls at -O3 only.
target_compile_options(ft_filter PRIVATE $<$<NOT:$<CONFIG:Debug>>:-O3>)
