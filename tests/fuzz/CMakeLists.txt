# Fuzz targets (issue 8). With FT_FUZZ=ON (the `fuzz` preset: clang, libFuzzer, ASan, UBSan)
# each target is a libFuzzer binary and `fuzz.<name>` runs it for FT_FUZZ_SECONDS on its seed
# corpus. In every other build each target is linked to replay_main.cpp and
# `fuzz_regression.<name>` runs the seed corpus and every crash found so far (corpus/<name>/
# holds both) through it, so the regular suite keeps them as regression tests.
option(FT_FUZZ "Build the fuzz targets with libFuzzer (needs clang)" OFF)
set(FT_FUZZ_SECONDS 30 CACHE STRING "seconds per fuzz target in the fuzz.<name> tests")

# name, then the libraries it links (comma-separated)
set(targets
  config ft_daemon
  calibration ft_camera
  glove ft_model
  points ft_calibration
  frames_csv ft_sources
  segmentation ft_vision
  matcher ft_matching
  blobs_log ft_publish,ft_pipeline,ft_sim)

set(all_fuzzers "")
while(targets)
  list(POP_FRONT targets name libraries)
  string(REPLACE "," ";" libraries "${libraries}")
  set(target fuzz_${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(FT_FUZZ)
    add_executable(${target} ${name}_fuzz.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    # libFuzzer adds what it finds to a working corpus in the build tree, never to the sources.
    set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus_${name})
    file(MAKE_DIRECTORY ${work})
    add_test(NAME fuzz.${name}
      COMMAND ${target} -seed=1 -max_total_time=${FT_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048
              -print_final_stats=1 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/crash_${name}_
              ${work} ${corpus})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 600
      ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
  else()
    add_executable(${target} ${name}_fuzz.cpp replay_main.cpp)
    add_test(NAME fuzz_regression.${name} COMMAND ${target} ${corpus})
    set_tests_properties(fuzz_regression.${name} PROPERTIES ENVIRONMENT "TMPDIR=${FT_TEST_TMPDIR}")
  endif()
  target_link_libraries(${target} PRIVATE ${libraries} ft_warnings)
  list(APPEND all_fuzzers ${target})
endwhile()
add_custom_target(fuzzers DEPENDS ${all_fuzzers})
