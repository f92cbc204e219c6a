# ctest calibrate_smoke: simulated wave → fingertrack-calibrate, and its bad-input exits.
#   cmake -DTOOL=path/to/fingertrack-calibrate -DOUT=dir -DDAEMON=path/to/fingertrackd
#         -DSOURCE_DIR=repository -P calibrate_smoke.cmake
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

# --- Known distances: the glove and a wand (issue 5) ---------------------------------------------
# A number printed by the tool as "LABEL VALUE" must be at most `limit`.
function(expect_at_most label limit)
  string(REGEX MATCH "${label} ([0-9.]+)" found "${output}")
  if(NOT found OR CMAKE_MATCH_1 GREATER limit)
    message(FATAL_ERROR "expected '${label}' at most ${limit}, got '${found}':\n${output}")
  endif()
  message(STATUS "${label} ${CMAKE_MATCH_1} (at most ${limit})")
endfunction()
# Each number of the YAML sequence `key: [a, b, c]` in `path` within [low_k, high_k] (CMake
# compares real numbers with LESS / GREATER; its math() is integer-only, so the bounds are given).
function(expect_sequence_within path key lows highs)
  file(READ "${path}" yaml)
  string(REGEX MATCH "${key}: \\[ *([-0-9.e+]+), *([-0-9.e+]+), *([-0-9.e+]+) *\\]" found "${yaml}")
  if(NOT found)
    message(FATAL_ERROR "${path} lacks ${key}: [a, b, c]:\n${yaml}")
  endif()
  set(values "${CMAKE_MATCH_1};${CMAKE_MATCH_2};${CMAKE_MATCH_3}")
  foreach(k RANGE 0 2)
    list(GET values ${k} value)
    list(GET lows ${k} low)
    list(GET highs ${k} high)
    if(value LESS low OR value GREATER high)
      message(FATAL_ERROR "${path}: ${key}[${k}] = ${value}, expected within [${low}, ${high}]")
    endif()
  endforeach()
  message(STATUS "${key}: ${values} (within ${lows} .. ${highs})")
endfunction()

# The default rig (converging: the wave alone is refused above) with a simulated 30 s wave (10 %
# outliers) and a 10 s glove capture, then a wand capture instead: the glove's link lengths, and
# the wand's length, fix the focal lengths and the scale (no --baseline-m). The goals of issue 5.
set(GLOVE "${SOURCE_DIR}/config/glove.yaml")
run(0 --simulate-points "${OUT}/known.csv" --samples 3000 --seed 5 --outlier-fraction 0.1 --glove "${GLOVE}"
    --simulate-glove-blobs "${OUT}/glove.lcmlog" --simulate-wand-blobs "${OUT}/wand.lcmlog" --wand-length-m 0.3
    --ball-frames 1000 --simulate-truth "${OUT}/truth.yaml")
expect_files("${OUT}/glove.lcmlog" "${OUT}/wand.lcmlog" "${OUT}/truth.yaml")
foreach(known IN ITEMS glove wand)
  if(known STREQUAL "glove")
    set(capture --glove "${GLOVE}" --glove-capture "blobs:${OUT}/glove.lcmlog")
  else()
    set(capture --wand-capture "blobs:${OUT}/wand.lcmlog" --wand-length-m 0.3)
  endif()
  run(0 --points "${OUT}/known.csv" --image-size 1280x1024 ${capture} --out "${OUT}/${known}.yaml"
      --compare "${OUT}/truth.yaml" --report "${OUT}/${known}_report")
  if(NOT output MATCHES "\\(scale: ${known}\\)" OR NOT output MATCHES "${known}: 1000 frames, [0-9]+ used")
    message(FATAL_ERROR "the ${known} capture did not scale the calibration:\n${output}")
  endif()
  expect_yaml("${OUT}/${known}.yaml")
  file(READ "${OUT}/${known}.yaml" yaml)
  if(NOT yaml MATCHES "# scale: ${known}; the known distances give the baseline 1\\.21")
    message(FATAL_ERROR "${known}.yaml does not say its scale came from the ${known}:\n${yaml}")
  endif()
  file(READ "${OUT}/${known}_report/report.txt" report)
  if(NOT report MATCHES "scale: ${known}")
    message(FATAL_ERROR "the ${known} report does not name the scale source:\n${report}")
  endif()
  expect_at_most("camera 0 focal error" 0.5)
  expect_at_most("camera 1 focal error" 0.5)
  expect_at_most("rotation error" 0.05)
  expect_at_most("translation direction error" 0.1)
  expect_at_most("baseline error" 0.2)
endforeach()
# The tape wins over the known distances when both are given.
run(0 --points "${OUT}/known.csv" --image-size 1280x1024 --wand-capture "blobs:${OUT}/wand.lcmlog" --wand-length-m 0.3
    --baseline-m 1.2175 --out "${OUT}/tape.yaml")
if(NOT output MATCHES "\\(scale: tape\\)" OR NOT output MATCHES "baseline from the known distances 1\\.21")
  message(FATAL_ERROR "tape and wand scale not both reported:\n${output}")
endif()

# Glove fitting: a user's glove 1-3 mm off the shipped one (links 47.0, 28.5, 21.5 mm, hot spot
# (5.0, 8.5, 1.0) mm), moving and held on a table point, measured with the wand-scaled calibration
# and the shipped glove as the nominal one: links within 0.1 mm, hot spot within 0.3 mm (each
# coordinate within 0.17 mm).
file(WRITE "${OUT}/users_glove.yaml" "%YAML:1.0\n---\nglove_id: 0\nhandedness: right\nlink_lengths_mm: [47.0, 28.5, 21.5]\n"
     "ball_diameter_mm: 9.0\ntip_offset_mm: [5.0, 8.5, 1.0]\n")
run(0 --glove "${OUT}/users_glove.yaml" --simulate-glove-blobs "${OUT}/users_moving.lcmlog"
    --simulate-pivot-blobs "${OUT}/users_pivot.lcmlog" --ball-frames 300 --seed 7 --outlier-fraction 0.1)
run(0 --fit-glove "${OUT}/fitted_glove.yaml" --calibration "${OUT}/wand.yaml" --glove "${GLOVE}"
    --glove-capture "blobs:${OUT}/users_moving.lcmlog" --pivot-capture "blobs:${OUT}/users_pivot.lcmlog")
message(STATUS "${output}")
if(NOT output MATCHES "^links .* mm from [0-9]+ frames; tip offset .* pivot RMS")
  message(FATAL_ERROR "--fit-glove did not print the fit:\n${output}")
endif()
expect_sequence_within("${OUT}/fitted_glove.yaml" link_lengths_mm "46.9;28.4;21.4" "47.1;28.6;21.6")
expect_sequence_within("${OUT}/fitted_glove.yaml" tip_offset_mm "4.83;8.33;0.83" "5.17;8.67;1.17")
execute_process(COMMAND "${DAEMON}" --source sim --glove "${OUT}/fitted_glove.yaml" --seconds 0.3 --quiet
                        --lcm-url "file://${OUT}/daemon.lcmlog?mode=w"
                RESULT_VARIABLE status OUTPUT_VARIABLE daemon_output ERROR_VARIABLE daemon_output)
if(NOT status EQUAL 0 OR NOT daemon_output MATCHES "fitted_glove.yaml")
  message(FATAL_ERROR "fingertrackd --glove fitted_glove.yaml exited ${status}:\n${daemon_output}")
endif()

# Bad glove, wand and fitting inputs: one line, exit code 2, nothing written.
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --glove "${GLOVE}" --glove-capture "blobs:${OUT}/missing.lcmlog"
    --out "${OUT}/x.yaml")
expect_one_line_error("^command line: --glove-capture = blobs:.*missing.lcmlog: cannot be read as an LCM log$")
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --wand-capture "blobs:${OUT}/wand.lcmlog" --wand-length-m 0
    --out "${OUT}/x.yaml")
expect_one_line_error("^command line: --wand-length-m = 0: must be")
run(2 --simulate-wand-blobs "${OUT}/x.lcmlog")
expect_one_line_error("^command line: --wand-length-m = 0: must be")
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --glove "${GLOVE}" --glove-capture "${OUT}/glove.lcmlog"
    --out "${OUT}/x.yaml")
expect_one_line_error("^command line: --glove-capture = .*glove.lcmlog: must be blobs:FILE")
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --glove "${GLOVE}" --glove-capture "blobs:${OUT}/known.csv"
    --out "${OUT}/x.yaml")
expect_one_line_error("known.csv: (cannot be read as an LCM log|holds no FINGERTRACK_BLOBS events)")
# The wave's one-blob frames are no glove capture.
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --glove "${GLOVE}" --glove-capture "blobs:${OUT}/wave.lcmlog"
    --out "${OUT}/x.yaml")
expect_one_line_error("glove frames = .*identified")
run(2 --fit-glove "${OUT}/x_glove.yaml" --glove "${GLOVE}" --glove-capture "blobs:${OUT}/users_moving.lcmlog"
    --pivot-capture "blobs:${OUT}/users_pivot.lcmlog")
expect_one_line_error("^command line: --calibration: is required with --fit-glove")
run(2 --fit-glove "${OUT}/x_glove.yaml" --calibration "${OUT}/wand.yaml" --glove "${GLOVE}"
    --glove-capture "blobs:${OUT}/users_moving.lcmlog" --pivot-capture "blobs:${OUT}/users_moving.lcmlog")
expect_one_line_error("pivot")
if(EXISTS "${OUT}/x.yaml" OR EXISTS "${OUT}/x_glove.yaml" OR EXISTS "${OUT}/x.lcmlog")
  message(FATAL_ERROR "a refused run wrote its output")
endif()

# Live glove capture: the wave from the points file, the gloved hand rendered by the simulator
# (sim:slow, on the same simulated rig) for 3 s of its clock, kept where each camera shows four
# blobs, recorded as a blobs: log that calibrates again to the same glove frames. (sim:slow turns
# the hand little, so this checks the path, not the accuracy: see docs/calibration.md.)
run(0 --points "${OUT}/known.csv" --image-size 1280x1024 --source sim:slow --capture-glove 3 --glove "${GLOVE}"
    --record-glove "${OUT}/live_glove.lcmlog" --out "${OUT}/live_glove.yaml")
string(REGEX MATCH "glove capture: time limit reached, ([0-9]+) of [0-9]+ frame sets with 4 blobs" found "${output}")
set(live_frames "${CMAKE_MATCH_1}")
if(NOT found OR live_frames LESS 100 OR NOT output MATCHES "\\(scale: glove\\)")
  message(FATAL_ERROR "live glove capture unexpected:\n${output}")
endif()
run(0 --points "${OUT}/known.csv" --image-size 1280x1024 --glove "${GLOVE}" --glove-capture "blobs:${OUT}/live_glove.lcmlog"
    --out "${OUT}/live_glove_again.yaml")
if(NOT output MATCHES "glove: ${live_frames} frames")
  message(FATAL_ERROR "the recorded live glove capture did not give the same ${live_frames} frames:\n${output}")
endif()
run(2 --points "${OUT}/known.csv" --image-size 1280x1024 --capture-glove 3 --out "${OUT}/x.yaml")
expect_one_line_error("^command line: --capture-glove = 3: needs --source$")
