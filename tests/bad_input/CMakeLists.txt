# Issue 8's table of bad inputs: every case runs a real tool and asserts exit code 2, one stderr
# line naming file, key, value and rule, and nothing written. docs/bad_input.md holds the table.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
set(script ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs.py)
set(replay ${CMAKE_CURRENT_BINARY_DIR}/replay)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${script})

# A valid replay directory (calibration, glove, frames) for the cases to break one thing in.
add_test(NAME bad_input.render_replay
  COMMAND ${CMAKE_COMMAND} -E env $<TARGET_FILE:fingertrack-sim> render --scenario static --frames 3
          --out ${replay})
set_tests_properties(bad_input.render_replay PROPERTIES FIXTURES_SETUP bad_input_replay)

execute_process(COMMAND ${Python3_EXECUTABLE} ${script} --list OUTPUT_VARIABLE ids
                COMMAND_ERROR_IS_FATAL ANY)
string(REPLACE "\n" ";" ids "${ids}")
foreach(id IN LISTS ids)
  if(id)
    add_test(NAME bad_input.${id}
      COMMAND ${Python3_EXECUTABLE} ${script} --bin-dir ${PROJECT_BINARY_DIR}/tools --run ${id})
    set_tests_properties(bad_input.${id} PROPERTIES FIXTURES_REQUIRED bad_input_replay
      ENVIRONMENT "FT_BAD_INPUT_REPLAY=${replay};TMPDIR=${FT_TEST_TMPDIR}" TIMEOUT 120)
  endif()
endforeach()

add_test(NAME bad_input.table_in_docs
  COMMAND ${Python3_EXECUTABLE} ${script} --check-doc ${PROJECT_SOURCE_DIR}/docs/bad_input.md)
