# tests of ft_sim
ft_add_test(sim_test
  SOURCES rig_scenario_test.cpp motion_test.cpp render_test.cpp replay_test.cpp wave_test.cpp
  DEPS ft_sim)
