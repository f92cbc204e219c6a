#pragma once
// A virtual GigE Vision stereo rig (docs/virtual_rig.md): the simulator's frames of a scenario,
// served in-process by Aravis's fake GigE Vision camera (ArvGvFakeCamera), one camera per
// loopback address, so that `fingertrackd --source aravis:SERIAL0,SERIAL1` connects to it
// exactly as to real cameras. Frames are rendered ahead into a ring by a thread of their own;
// the cameras' fill callbacks only copy. Aravis and GLib stay out of this header.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/model/glove.hpp"

// Aravis's type, declared as arvfakecamera.h does, so that tests can attach a feed to a camera.
using ArvFakeCamera = struct _ArvFakeCamera;

namespace fingertrack {

namespace sim {
class Simulator;
struct FrameTruth;
}

enum class RigTrigger {
  /// The cameras expose at their own frame rate (AcquisitionFrameRate), all on the same instants.
  kFreeRun,
  /// The cameras expose when the client fires TriggerSoftware (fingertrackd with trigger:
  /// software); each trigger shows the next frame of the scenario.
  kSoftware,
};

struct VirtualRigOptions {
  /// A scenario of `fingertrack-sim list`; its script repeats when it runs out.
  std::string scenario = "chess";
  int width_px = 1280;
  int height_px = 1024;
  /// Frame rate; the frame period is a whole number of µs (the fake camera's register).
  double fps_hz = 100.0;
  RigTrigger trigger = RigTrigger::kFreeRun;
  /// Share of GVSP packets each camera drops (ArvGvFakeCamera's gvsp-lost-ratio; the fake
  /// camera resends nothing, so a frame that lost one is incomplete at the host).
  double packet_loss = 0.0;
  /// One IPv4 address (or interface name) per camera, camera 0 first.
  std::vector<std::string> interfaces{"127.0.0.1", "127.0.0.2"};
  std::vector<std::string> serials{"FT_RIG0", "FT_RIG1"};
  /// GevSCPSPacketSize the cameras start with: jumbo-sized, as a GigE rig is set up.
  int packet_size_bytes = 8192;
  /// Frame sets rendered ahead of the cameras.
  int ring_frames = 32;
  /// 0 keeps the scenario's seed.
  std::uint64_t seed = 0;
  /// The cameras' serving threads run SCHED_FIFO (priority 10) instead of nice −10, as a
  /// camera's own hardware would keep its frame instants; needs root. For benchmarks: the
  /// fake camera busy-waits the last millisecond before each frame instant.
  bool realtime_serving = false;
  /// Remember which of the first this many frames each camera served (served()); 0 = none.
  std::int64_t record_served = 0;

  /// The frame period the cameras run at, µs.
  std::int64_t periodUs() const;
  Violations validate() const;
};

/// Per camera, cumulative; readable from any thread.
struct VirtualCameraStats {
  /// Frames filled (and then sent; packet loss drops packets, not frames).
  std::int64_t frames = 0;
  /// Free run: frame instants the camera's thread woke too late for (it sends the next one;
  /// the block ids show the gap, as a camera that skips an exposure shows it).
  std::int64_t missed_instants = 0;
  /// Frames whose set was not rendered yet: the fill waited for the render thread.
  std::int64_t render_waits = 0;
  /// Frames whose set had left the ring: rendered on the serving path instead.
  std::int64_t late_renders = 0;
  /// Frames the client asked for at a size other than the rig's: sent black.
  std::int64_t size_mismatches = 0;
  /// Free run: frame instants the camera's thread slept through and the rig woke it for (an
  /// Aravis fake camera timing fault, see VirtualRig::Impl::wakeLoop); each still served.
  std::int64_t wakeups = 0;
  /// The camera's GevSCPSPacketSize now (the client may change it).
  int packet_size_bytes = 0;
};

/// What fingertrackd needs beyond the calibration to run on the virtual rig as on a real one
/// (fingertrack-sim serve writes it as fingertrackd.yaml; the rig bench sets it directly).
struct VirtualRigDaemonSettings {
  /// GevSCPSPacketSize: jumbo, the client's to set, as on a real rig.
  int packet_size_bytes = 0;
  int buffer_count = 32;
  bool software_trigger = false;
  double software_trigger_hz = 0.0;
  /// A quarter of the frame period.
  double pair_tolerance_ms = 0.0;
  /// The served cameras share one clock, as PTP-synchronised cameras do: the daemon pairs by it
  /// (pipeline.pair_clock).
  std::string pair_clock = "device";
};

class VirtualRig {
 public:
  /// Throws InputError for invalid options or an unknown scenario.
  explicit VirtualRig(VirtualRigOptions options);
  ~VirtualRig();
  VirtualRig(const VirtualRig&) = delete;
  VirtualRig& operator=(const VirtualRig&) = delete;

  /// Renders the first ring, starts the render thread and the cameras. InputError when a
  /// camera cannot be served on its interface (no such address, GVCP port taken).
  void start();
  /// Renders the first ring and starts the render thread (start() does; tests of a bare
  /// ArvFakeCamera call it alone).
  void startRendering();
  /// Stops the cameras and the render thread; idempotent.
  void stop() noexcept;

  const VirtualRigOptions& options() const;
  /// The simulated rig: its geometry is the calibration the daemon must use.
  const Rig& rig() const;
  const GloveModel& glove() const;
  /// The simulator whose frames are served (frame k shows scenario frame k mod frameCount()).
  const sim::Simulator& simulator() const;
  std::int64_t periodNs() const;

  /// Frame id (GVSP block id) of served frame k: k mod 65535 + 1 (GigE Vision 1.x ids skip 0).
  static std::uint64_t frameIdOf(std::int64_t index);
  /// Device timestamp of served frame k (ns, the sim clock): the wall time of the first served
  /// frame plus k periods. The first frame is served at its instant; 0 before any is served.
  std::int64_t deviceTimeNs(std::int64_t index) const;
  /// Frames served so far by the camera that served the most (-1: none).
  std::int64_t lastIndexServed() const;

  VirtualCameraStats stats(CameraIndex camera) const;
  /// Whether `camera` served frame `index` (within options().record_served). Read it after
  /// stop(), or of frames well behind the serving ones.
  bool served(CameraIndex camera, std::int64_t index) const;

  /// truth.csv of served frames [0, lastIndexServed()] in fingertrack-sim render's format
  /// (index = served frame, t_ns = its device timestamp). InputError if it cannot be written.
  void writeTruth(const std::string& path) const;
  VirtualRigDaemonSettings daemonSettings() const;
  /// fingertrackd.yaml holding daemonSettings(). InputError if it cannot be written.
  void writeDaemonConfig(const std::string& path) const;
  /// calibration.yaml and glove.yaml the daemon tracks with.
  void writeCalibration(const std::string& calibration_path, const std::string& glove_path) const;

  /// Makes `camera` fill its buffers from this rig as camera `index` (start() does it for the
  /// rig's own cameras; tests call it on a bare ArvFakeCamera).
  void attach(ArvFakeCamera* camera, CameraIndex index);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// "free" or "software"; InputError(file, key, ...) otherwise.
RigTrigger parseRigTrigger(const std::string& text, const std::string& file, const std::string& key);

}  // namespace fingertrack
