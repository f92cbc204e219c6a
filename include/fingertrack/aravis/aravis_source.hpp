#pragma once
// GigE Vision and USB3 Vision cameras through Aravis 0.8 (docs/aravis.md): `--source
// aravis:CAM0,CAM1`. Each name is a serial number, an Aravis device id or an IP address; the
// camera keeps the width, height and pixel format it reports unless AravisOptions sets them.
// Aravis and GLib stay out of this header: their headers do not build warning-free here.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fingertrack/capture/clock_mapper.hpp"
#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

/// What starts an exposure. Software: the caller fires AravisSource::fireSoftwareTrigger().
/// Line: a hardware trigger on GenICam line N (TriggerSource = LineN), the way a stereo rig is
/// synchronised.
struct AravisTrigger {
  enum class Mode { kFreeRun, kSoftware, kLine };
  Mode mode = Mode::kFreeRun;
  int line = 0;

  bool operator==(const AravisTrigger&) const = default;
};

/// "free_run", "software" or "line:N"; nullopt for anything else.
std::optional<AravisTrigger> parseAravisTrigger(std::string_view text);
std::string toString(const AravisTrigger& trigger);

/// Camera settings; every unset one stays as the camera has it.
struct AravisOptions {
  std::optional<int> width_px;
  std::optional<int> height_px;
  /// A GenICam PixelFormat entry fingertrack reads: Mono8, Mono10, Mono12, Mono14, Mono16.
  std::optional<std::string> pixel_format;
  /// ExposureTime (or ExposureTimeAbs) in µs; setting it turns ExposureAuto off.
  std::optional<double> exposure_us;
  /// Gain in the camera's unit (dB for the GenICam Gain feature, raw steps for GainRaw).
  std::optional<double> gain_db;
  /// AcquisitionFrameRate; free run only (a trigger sets the rate otherwise).
  std::optional<double> frame_rate_hz;
  std::optional<AravisTrigger> trigger;
  /// Buffers pushed to each stream at start: frames that may wait while the grab thread is busy.
  int buffer_count = 16;
  /// GigE Vision GevSCPSPacketSize in bytes (jumbo frames: 8000 and more); unset = camera's.
  std::optional<int> packet_size_bytes;
  /// Loss of a GigE camera (docs/aravis.md, "Loss"): once its stream has delivered nothing for
  /// probe_after_ms, the camera is asked on a GVCP socket of its own (GvcpProbe) whether it is
  /// still there and still controlled, up to probe_attempts times, probe_timeout_ms each; no
  /// answer, or nobody in control, is kDeviceLost. Asked again every probe_after_ms while the
  /// stream stays silent (a camera waiting for its trigger answers). 0 = only Aravis's
  /// heartbeat, which takes about 6 s.
  double probe_after_ms = 1000.0;
  double probe_timeout_ms = 200.0;
  int probe_attempts = 3;
  /// Maps each camera's timestamps to host time (docs/aravis.md, "Timestamps"). min_latency_ns
  /// is the floor from the end of exposure to the frame's arrival (readout and transfer).
  ClockMapperOptions clock;

  Violations validate() const;
};

/// A camera Aravis discovers on the host's interfaces.
struct AravisDeviceInfo {
  std::string device_id;
  std::string serial_number;
  std::string address;
  std::string vendor;
  std::string model;
  std::string protocol;
};

/// Scans every interface (arv_update_device_list) and lists what answered.
std::vector<AravisDeviceInfo> discoverAravisDevices();

/// What a camera runs with after start(), read back from the camera.
struct AravisCameraSettings {
  std::string device_id;
  std::string serial_number;
  std::string address;
  int width_px = 0;
  int height_px = 0;
  std::string pixel_format;
  /// NaN-free: 0 when the camera has no such feature.
  double exposure_us = 0.0;
  double gain_db = 0.0;
  double frame_rate_hz = 0.0;
  AravisTrigger trigger;
  bool trigger_known = false;
};

class AravisSource : public FrameSource {
 public:
  AravisSource(std::vector<std::string> camera_names, AravisOptions options);
  ~AravisSource() override;
  AravisSource(const AravisSource&) = delete;
  AravisSource& operator=(const AravisSource&) = delete;

  int cameraCount() const override;
  CameraStream& camera(CameraIndex index) override;
  bool live() const override { return true; }
  TimeNs wallOffsetNs() const override;
  void start() override;
  void stop() noexcept override;

  /// Valid after start().
  const AravisCameraSettings& settings(CameraIndex index) const;
  /// Fires TriggerSoftware on every camera, in index order (they expose a few hundred µs
  /// apart: a rig that needs simultaneous exposures uses a hardware line). False when a camera
  /// refused or the source is not running.
  bool fireSoftwareTrigger() noexcept;
  /// "aravis:CAM0,CAM1", the file of every InputError the source raises.
  const std::string& spec() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The daemon's factory: validates the options (InputError naming the spec) and builds an
/// unstarted source; cameras are looked up and configured by start().
std::unique_ptr<AravisSource> openAravisSource(const std::vector<std::string>& camera_names,
                                               const AravisOptions& options);

}  // namespace fingertrack
