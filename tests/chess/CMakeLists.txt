# The chess demo (issue 6): board logic against hand-made cases and the simulator's board, and
# fingertrack-chess end to end over udpm in a private network namespace.
ft_add_test(chess_test SOURCES board_test.cpp game_test.cpp render_test.cpp DEPS ft_chess ft_sim)

# fingertrackd's simulated chess scenario (source sim) → udpm → fingertrack-chess, which must
# print exactly the scripted moves (chess_e2e_plan derives them from the scenario's move list
# and timeline). Real time, so that the subscriber's socket never overflows.
add_executable(chess_e2e_plan chess_e2e_plan.cpp)
target_link_libraries(chess_e2e_plan PRIVATE ft_sim ft_warnings)
add_test(NAME chess_e2e_udpm
         COMMAND /bin/sh ${FT_NETNS_RUN} /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/chess_e2e_run.sh
                 $<TARGET_FILE:fingertrackd> $<TARGET_FILE:fingertrack-chess> $<TARGET_FILE:chess_e2e_plan>
                 ${FT_TEST_TMPDIR})
set_tests_properties(chess_e2e_udpm PROPERTIES TIMEOUT 300 ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
