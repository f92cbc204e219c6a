# ctest calibrate_smoke: simulated wave → fingertrack-calibrate, and its bad-input exits.
#   cmake -DTOOL=path/to/fingertrack-calibrate -DOUT=dir -P calibrate_smoke.cmake
file(REMOVE_RECURSE "${OUT}")
file(MAKE_DIRECTORY "${OUT}")

function(run expected_status)
  execute_process(COMMAND "${TOOL}" ${ARGN} RESULT_VARIABLE status OUTPUT_VARIABLE output ERROR_VARIABLE errors)
  if(NOT status EQUAL expected_status)
    message(FATAL_ERROR "fingertrack-calibrate ${ARGN} exited ${status}, expected ${expected_status}:\n${output}\n${errors}")
  endif()
  set(output "${output}" PARENT_SCOPE)
  set(errors "${errors}" PARENT_SCOPE)
endfunction()

function(expect_one_line_error pattern)
  string(STRIP "${errors}" line)
  if(line MATCHES "\n" OR NOT line MATCHES "${pattern}")
    message(FATAL_ERROR "expected one line matching '${pattern}', got:\n${errors}")
  endif()
endfunction()

function(expect_files)
  foreach(file IN LISTS ARGN)
    if(NOT EXISTS "${file}")
      message(FATAL_ERROR "${file} was not written")
    endif()
  endforeach()
endfunction()

function(expect_yaml path)
  file(READ "${path}" yaml)
  foreach(key image_width K1 D1 K2 D2 R T T_world_cam0)
    if(NOT yaml MATCHES "${key}:")
      message(FATAL_ERROR "${path} lacks ${key}:\n${yaml}")
    endif()
  endforeach()
endfunction()

run(0 --simulate-points "${OUT}/tilted.csv" --tilt-deg 20 --samples 1000 --seed 3)
run(0 --points "${OUT}/tilted.csv" --image-size 1280x1024 --out "${OUT}/calibration.yaml" --baseline-m 1.2
    --report "${OUT}/report")
message(STATUS "${output}")
expect_yaml("${OUT}/calibration.yaml")
expect_files("${OUT}/report/report.txt" "${OUT}/report/residual_histogram.png" "${OUT}/report/coverage_cam0.png"
             "${OUT}/report/coverage_cam1.png" "${OUT}/report/accuracy_map.png")
file(READ "${OUT}/report/report.txt" report)
if(NOT report MATCHES "reprojection RMS" OR NOT report MATCHES "outliers" OR NOT report MATCHES "advice")
  message(FATAL_ERROR "report.txt incomplete:\n${report}")
endif()

# Live capture from the simulated waved marker (as fast as the simulator renders), saved as a
# points file and a blobs: log; both calibrate again offline to the same samples.
run(0 --source sim:wave --samples 1200 --baseline-m 1.2175 --out "${OUT}/wave.yaml" --save-points "${OUT}/wave.csv"
    --record "${OUT}/wave.lcmlog" --report "${OUT}/wave_report")
if(NOT output MATCHES "capture: target reached" OR NOT output MATCHES "1200 / 1200 samples"
   OR NOT output MATCHES "samples 1200, inliers")
  message(FATAL_ERROR "sim:wave capture output unexpected:\n${output}")
endif()
expect_yaml("${OUT}/wave.yaml")
expect_files("${OUT}/wave.csv" "${OUT}/wave.lcmlog" "${OUT}/wave_report/accuracy_map.png")
run(0 --source "blobs:${OUT}/wave.lcmlog" --image-size 1280x1024 --samples 1200 --baseline-m 1.2175
    --out "${OUT}/replayed.yaml")
if(NOT output MATCHES "samples 1200, inliers")
  message(FATAL_ERROR "blobs: replay did not give the 1200 samples:\n${output}")
endif()
run(0 --points "${OUT}/wave.csv" --image-size 1280x1024 --baseline-m 1.2175 --out "${OUT}/offline.yaml")

# Table frame from three simulated resting-marker captures, placed into the wave's calibration
# (the wave's camera 1 looks 15° down) and into an existing calibration file.
run(0 --simulate-table "${OUT}/table" --tilt-deg -15 --marker-height-m 0.0045)
run(0 --points "${OUT}/wave.csv" --image-size 1280x1024 --baseline-m 1.2175 --out "${OUT}/table.yaml"
    --table-points "${OUT}/table_origin.csv,${OUT}/table_x.csv,${OUT}/table_y.csv" --marker-height-m 0.0045)
if(NOT output MATCHES "table frame: camera 0 at \\(0\\.3[5-6][0-9]+, 0\\.6[01][0-9]+, 0\\.8[5-6][0-9]+\\) m")
  message(FATAL_ERROR "table frame far from the simulated camera 0 at (0.360, 0.609, 0.857) m:\n${output}")
endif()
run(0 --calibration "${OUT}/wave.yaml" --out "${OUT}/table_only.yaml"
    --table-points "${OUT}/table_origin.csv,${OUT}/table_x.csv,${OUT}/table_y.csv" --marker-height-m 0.0045)
run(2 --calibration "${OUT}/wave.yaml" --out "${OUT}/swapped.yaml"
    --table-points "${OUT}/table_origin.csv,${OUT}/table_y.csv,${OUT}/table_x.csv" --marker-height-m 0.0045)
expect_one_line_error("swapped")

# The default simulated rig's optical axes meet: refused, nothing written.
run(0 --simulate-points "${OUT}/converging.csv" --samples 1000)
run(2 --points "${OUT}/converging.csv" --image-size 1280x1024 --out "${OUT}/refused.yaml" --report "${OUT}/refused")
expect_one_line_error("converging.csv: camera [01] focal_sigma_pct = .*undetermined")
if(EXISTS "${OUT}/refused.yaml")
  message(FATAL_ERROR "a refused calibration was written")
endif()
# …but the report says why and what to do.
file(READ "${OUT}/refused/report.txt" report)
if(NOT report MATCHES "calibration refused" OR NOT report MATCHES "advice:")
  message(FATAL_ERROR "refused report incomplete:\n${report}")
endif()
run(2 --source sim:bogus --out "${OUT}/x.yaml")
expect_one_line_error("sim:bogus")

run(2 --points "${OUT}/tilted.csv" --image-size 1280 --out "${OUT}/x.yaml")
expect_one_line_error("^command line: --image-size = 1280: must be WIDTHxHEIGHT")
file(WRITE "${OUT}/bad.csv" "t_ns,u0,v0,u1,v1\n1,2,3,4,5\n2,2,3,four,5\n")
run(2 --points "${OUT}/bad.csv" --image-size 1280x1024 --out "${OUT}/x.yaml")
expect_one_line_error("bad.csv: line 3 = 2,2,3,four,5: pixel coordinates must be finite numbers$")
run(2 --points "${OUT}/tilted.csv" --image-size 1280x1024)
expect_one_line_error("^command line: --out: is required")
run(2 --points "${OUT}/tilted.csv" --image-size 1280x1024 --out "${OUT}/x.yaml" --baseline-m abc)
expect_one_line_error("^fingertrack-calibrate: .*baseline-m")
