%YAML:1.0
---
source:
  # sim[:SCENARIO] | replay:DIR | blobs:FILE | aravis:CAM0,CAM1 | v4l2:/dev/videoA,/dev/videoB
  spec: "sim"
  sim:
    # simulated motion (fingertrack-sim list); the script repeats endlessly
    scenario: "chess"
    # simulated frame rate; 0 keeps the scenario's (120)
    fps_hz: 0
    # 0 = as fast as possible, 1 = real time
    rate: 1
    # stop after this many frame sets; 0 = endless
    max_frames: 0
    # render this many sets at start and loop them (latency benchmark); 0 = render live
    prerender_frames: 0
    # random seed; 0 keeps the scenario's
    seed: 0
  replay:
    # 0 = as fast as possible, 1 = real time
    rate: 0
  aravis:
    # image width to set; unset = the camera's
    # (unset) width_px
    # image height to set; unset = the camera's
    # (unset) height_px
    # Mono8 | Mono10 | Mono12 | Mono14 | Mono16 (wider formats keep their top 8 bits)
    # (unset) pixel_format
    # ExposureTime, µs (turns ExposureAuto off)
    # (unset) exposure_us
    # Gain in the camera's unit (dB for Gain, steps for GainRaw)
    # (unset) gain_db
    # AcquisitionFrameRate in free run, Hz
    # (unset) frame_rate_hz
    # free_run | software | "line:N" (quoted; a hardware-synchronised rig)
    # (unset) trigger
    # with trigger: software, the daemon triggers every camera at this rate, Hz
    software_trigger_hz: 0
    # stream buffers per camera
    buffer_count: 16
    # GevSCPSPacketSize (jumbo frames: 8000 and more)
    # (unset) packet_size_bytes
    # a GigE camera silent this long is asked (a GVCP register read) whether it is still there, ms; 0 = Aravis's heartbeat alone (about 6 s)
    probe_after_ms: 1000
    # how long each ask waits for the camera's answer, ms
    probe_timeout_ms: 200
    # asks unanswered before a silent camera is lost
    probe_attempts: 3
  v4l2:
    # frame width to request; 0 = the driver's
    width_px: 0
    # frame height to request; 0 = the driver's
    height_px: 0
    # GREY | Y16 | YUYV; empty = the driver's, else the first of these offered
    pixel_format: ""
    # mmap buffers to ask the driver for
    buffer_count: 4
    # V4L2_CID_EXPOSURE_ABSOLUTE to set, µs; 0 = the driver's
    exposure_us: 0
    # VIDIOC_S_PARM frame rate, Hz; 0 = the driver's
    frame_rate_hz: 0
rig:
  # stereo calibration; empty = the simulated rig (sim) or DIR/calibration.yaml (replay)
  calibration_file: ""
glove:
  # glove file (lengths, id, handedness); empty = the default glove or DIR/glove.yaml (replay)
  file: ""
lcm:
  # LCM URL; ttl=0 keeps multicast on this host, file://out.lcmlog?mode=w writes a log
  url: "udpm://239.255.76.67:7667?ttl=0"
  # FINGERTRACK_STATUS rate (also sent at once on any state change), Hz, ≥ 1
  status_rate_hz: 1
  # FINGERTRACK_DEBUG_IMAGE rate, Hz; 0 = off
  debug_image_rate_hz: 0
  # debug images are shrunk by this factor per side
  debug_image_downsample: 4
pipeline:
  # stereo pairing tolerance, ms; 0 = min(1/4 frame period, 2 ms)
  pair_tolerance_ms: 0
  # host | device: pair by host-mapped times, or by the cameras' own clock when they share one (PTP, the virtual rig)
  pair_clock: "host"
  # frame sets waiting for tracking (live sources); the oldest is dropped when full
  queue_capacity: 4
  # capture threads wake up this often to check for shutdown, ms
  grab_timeout_ms: 100
  # a camera without a frame for this many frame periods (and stall_min_ms) is stalled
  stall_periods: 3
  # the shortest silence that counts as a stall, ms
  stall_min_ms: 30
  # a lost camera is reopened after this long, then at doubling intervals, ms
  reconnect_initial_ms: 100
  # the longest interval between two attempts to reopen a lost camera, ms
  reconnect_max_ms: 2000
  # exit 1 once every camera has been lost this long at once, ms; 0 = at once
  devices_lost_exit_ms: 10000
  # learn static reflections for this long at start while no glove is seen, s; 0 = off
  mask_learn_s: 0
  # where the static-reflection mask is saved (and loaded from when it exists)
  mask_file: ""
  # LCM log of the blobs of every frame set plus the outputs (blobs:FILE replays it)
  record_file: ""
  # stop after this long, s; 0 = until a signal or the end of the data
  run_seconds: 0
tracker:
  # a blob this close to a marker's predicted pixel is its single-camera observation
  image_association_px: 3
  reconstruction:
    segment:
      # 8-bit threshold of marker pixels (DN)
      threshold: 190
      # smaller blobs are noise
      min_area_px: 3
      # larger blobs are not markers
      max_area_px: 4000
      # major/minor axis ratio above which a blob is not a ball
      max_elongation: 4
      # area / bounding box below which a blob is not a ball
      min_fill: 0.25
    epipolar:
      # half-width of the epipolar band a partner blob must lie in, px
      band_px: 2
      # candidates nearer than this are rejected, m
      min_depth: 0.05
      # candidates farther than this are rejected, m
      max_depth: 5
      # largest reprojection error of a triangulated candidate, px
      max_reprojection_px: 2
    matcher:
      # link-length tolerance of the sphere chain, m
      length_tolerance: 0.0025
      # distance of p3 from the finger plane, m
      planarity_tolerance: 0.003
      # tolerance of the bend direction, rad
      convexity_tolerance: 0.1396263402
      # largest joint angle, rad
      max_bend: 2.094395102
      # a candidate farther than this from the predicted marker is not it, m
      prior_gate: 0.015
      # fewest identified markers of a partial chain
      min_partial_markers: 2
  filter:
    # σ per coordinate of a triangulated marker, m
    marker_sigma: 0.00015
    # σ per coordinate of a single-camera blob centroid, px
    image_sigma_px: 0.3
    # the biological constraint β ≈ ratio · α
    joint_constraint_ratio: 0.6666666667
    # σ of that constraint, degrees
    joint_constraint_sigma_deg: 5
    # probability inside each chi-square gate
    gate_probability: 0.9999
    # the track is LOST after this long without an accepted measurement, s
    lost_after_s: 0.1
    # reset after this many steps whose measurements were all rejected
    max_consecutive_rejected_steps: 5
    # FINGERTRACK_POSE_PREDICTED is this far ahead (latency compensation), s
    prediction_horizon_s: 0.05
    process:
      # white jerk density of the constant-acceleration model, m/s³/√Hz
      jerk_noise: 10
      # white angular acceleration density, rad/s²/√Hz
      angular_acceleration_noise: 4
      # white joint acceleration density, rad/s²/√Hz
      joint_acceleration_noise: 10
      # joint rate random walk density, rad/s/√Hz
      joint_rate_noise: 3
  grab:
    # α at or above which a grab starts (after the dwell), degrees
    grab_threshold_deg: 55
    # α at or below which it ends (after the dwell), degrees
    release_threshold_deg: 40
    # α must stay past a threshold this long before the event, s
    min_dwell_s: 0.01
