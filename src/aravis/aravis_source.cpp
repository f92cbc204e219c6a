#include "fingertrack/aravis/aravis_source.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <utility>

#include "fingertrack/aravis/frame_decoding.hpp"
#include "fingertrack/aravis/gvcp_probe.hpp"
#include "fingertrack/core/input_error.hpp"

namespace fingertrack {

namespace {

/// When Aravis received the frame (it stamps buffers with CLOCK_REALTIME), on CLOCK_MONOTONIC.
TimeNs receivedHostNs(std::uint64_t system_timestamp_ns, TimeNs arrival_t_ns) noexcept {
  if (system_timestamp_ns == 0) return arrival_t_ns;
  return std::min(static_cast<TimeNs>(system_timestamp_ns) - wallMinusMonotonicNs(),
                  arrival_t_ns);
}

/// Owns the GError of one Aravis call.
class ArvError {
 public:
  ArvError() = default;
  ArvError(const ArvError&) = delete;
  ArvError& operator=(const ArvError&) = delete;
  ~ArvError() { clear(); }
  GError** out() {
    clear();
    return &error_;
  }
  explicit operator bool() const { return error_ != nullptr; }
  std::string message() const { return error_ != nullptr ? error_->message : ""; }
  void clear() {
    if (error_ != nullptr) g_error_free(error_);
    error_ = nullptr;
  }

 private:
  GError* error_ = nullptr;
};

std::string orEmpty(const char* text) { return text != nullptr ? text : ""; }

/// Bits per pixel of the unpacked Mono formats copyMonoToGrey8 reads, 0 for any other.
int monoBits(ArvPixelFormat format) {
  switch (format) {
    case ARV_PIXEL_FORMAT_MONO_8: return 8;
    case ARV_PIXEL_FORMAT_MONO_10: return 10;
    case ARV_PIXEL_FORMAT_MONO_12: return 12;
    case ARV_PIXEL_FORMAT_MONO_14: return 14;
    case ARV_PIXEL_FORMAT_MONO_16: return 16;
    default: return 0;
  }
}

bool isIpv4Address(const std::string& text) {
  in_addr address{};
  return inet_pton(AF_INET, text.c_str(), &address) == 1;
}

/// An IPv4 socket address in host byte order, 0 for anything else.
std::uint32_t ipv4Of(GSocketAddress* address) {
  if (!G_IS_INET_SOCKET_ADDRESS(address)) return 0;
  GInetAddress* inet = g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(address));
  if (g_inet_address_get_family(inet) != G_SOCKET_FAMILY_IPV4) return 0;
  const guint8* bytes = g_inet_address_to_bytes(inet);
  return (std::uint32_t{bytes[0]} << 24) | (std::uint32_t{bytes[1]} << 16) | (std::uint32_t{bytes[2]} << 8) | bytes[3];
}

std::string describeDevices(const std::vector<AravisDeviceInfo>& devices) {
  if (devices.empty()) return "Aravis found no camera";
  std::string text = "Aravis found";
  for (const AravisDeviceInfo& d : devices)
    text += " " + d.device_id + " (serial " + d.serial_number + ", " + d.address + ")";
  return text;
}

AravisDeviceInfo resolveCamera(const std::string& spec, const std::string& name,
                               const std::vector<AravisDeviceInfo>& devices) {
  for (const AravisDeviceInfo& d : devices)
    if (name == d.serial_number || name == d.device_id || name == d.address) return d;
  // A camera behind a router answers no broadcast discovery, but arv_camera_new reaches it by
  // address.
  if (isIpv4Address(name)) return {name, "", name, "", "", "GigEVision"};
  throw InputError(spec, "camera", name,
                   "no camera has this serial number, device id or address; " +
                       describeDevices(devices));
}

}  // namespace

std::optional<AravisTrigger> parseAravisTrigger(std::string_view text) {
  if (text == "free_run") return AravisTrigger{AravisTrigger::Mode::kFreeRun, 0};
  if (text == "software") return AravisTrigger{AravisTrigger::Mode::kSoftware, 0};
  constexpr std::string_view kLine = "line:";
  if (text.substr(0, kLine.size()) != kLine || text.size() == kLine.size() ||
      text.size() > kLine.size() + 2)
    return std::nullopt;
  int line = 0;
  for (char c : text.substr(kLine.size())) {
    if (c < '0' || c > '9') return std::nullopt;
    line = line * 10 + (c - '0');
  }
  return AravisTrigger{AravisTrigger::Mode::kLine, line};
}

std::string toString(const AravisTrigger& trigger) {
  switch (trigger.mode) {
    case AravisTrigger::Mode::kFreeRun: return "free_run";
    case AravisTrigger::Mode::kSoftware: return "software";
    case AravisTrigger::Mode::kLine: return "line:" + std::to_string(trigger.line);
  }
  return "unknown";
}

Violations AravisOptions::validate() const {
  Checks checks;
  if (width_px) checks.atLeast("width_px", *width_px, 1);
  if (height_px) checks.atLeast("height_px", *height_px, 1);
  if (pixel_format)
    checks.require(*pixel_format == "Mono8" || *pixel_format == "Mono10" ||
                       *pixel_format == "Mono12" || *pixel_format == "Mono14" ||
                       *pixel_format == "Mono16",
                   "pixel_format", *pixel_format,
                   "must be Mono8, Mono10, Mono12, Mono14 or Mono16 (unpacked grey)");
  if (exposure_us) checks.positive("exposure_us", *exposure_us);
  if (gain_db) checks.finite("gain_db", *gain_db);
  if (frame_rate_hz) checks.positive("frame_rate_hz", *frame_rate_hz);
  if (frame_rate_hz && trigger && trigger->mode != AravisTrigger::Mode::kFreeRun)
    checks.require(false, "frame_rate_hz", formatValue(*frame_rate_hz),
                   "applies to trigger free_run only; the trigger sets the rate");
  if (trigger) checks.inRange("trigger.line", trigger->line, 0, 99);
  checks.inRange("buffer_count", buffer_count, 2, 1024);
  if (packet_size_bytes) checks.inRange("packet_size_bytes", *packet_size_bytes, 576, 16384);
  checks.require(probe_after_ms == 0.0 || (probe_after_ms >= 10.0 && probe_after_ms <= 60000.0),
                 "probe_after_ms", formatValue(probe_after_ms), "must be 0 (off) or in [10, 60000]");
  checks.inRange("probe_timeout_ms", probe_timeout_ms, 1.0, 5000.0);
  checks.inRange("probe_attempts", probe_attempts, 1, 100);
  for (const Violation& v : clock.validate()) checks.require(false, "clock." + v.key, v.value, v.rule);
  return checks.take();
}

std::vector<AravisDeviceInfo> discoverAravisDevices() {
  arv_update_device_list();
  std::vector<AravisDeviceInfo> devices;
  const unsigned count = arv_get_n_devices();
  for (unsigned i = 0; i < count; ++i)
    devices.push_back({orEmpty(arv_get_device_id(i)), orEmpty(arv_get_device_serial_nbr(i)),
                       orEmpty(arv_get_device_address(i)), orEmpty(arv_get_device_vendor(i)),
                       orEmpty(arv_get_device_model(i)), orEmpty(arv_get_device_protocol(i))});
  return devices;
}

namespace {

class AravisCameraStream final : public CameraStream {
 public:
  AravisCameraStream(CameraIndex index, std::string spec, std::string given_name)
      : index_(index), spec_(std::move(spec)), given_name_(std::move(given_name)) {}
  ~AravisCameraStream() override { close(); }
  AravisCameraStream(const AravisCameraStream&) = delete;
  AravisCameraStream& operator=(const AravisCameraStream&) = delete;

  /// Connects and configures; InputError for a camera that does not answer or refuses a feature.
  void open(const AravisDeviceInfo& device, const AravisOptions& options);
  /// `resumed`: after a reconnect, the counters and frame numbers go on instead of restarting.
  void startAcquisition(bool resumed);
  void close() noexcept;
  /// close() for good: a reconnect() in another thread is waited for, and later ones refuse.
  void shutDown() noexcept;
  bool softwareTrigger() noexcept;
  bool reconnect() noexcept override;

  GrabStatus grab(CameraFrame& frame, TimeNs timeout_ns) noexcept override;
  CameraStats stats() const noexcept override;
  std::string name() const override {
    if (settings_.device_id.empty()) return "aravis:" + given_name_;
    return "aravis:" + settings_.device_id + " (" + settings_.address + ")";
  }
  const AravisCameraSettings& settings() const { return settings_; }

 private:
  [[noreturn]] void refuse(const std::string& feature, const std::string& value,
                           const std::string& rule) const {
    throw InputError(spec_, given_name_ + "." + feature, value, rule);
  }
  void setInteger(const char* feature, int value);
  void setFloat(const char* feature, double value, void (*set)(ArvCamera*, double, GError**),
                void (*bounds)(ArvCamera*, double*, double*, GError**));
  void setTrigger(const AravisTrigger& trigger);
  void readSettings(const AravisDeviceInfo& device, const AravisOptions& options);
  void createStream(int buffer_count);
  void openProbe();
  /// kDeviceLost once the stream has been silent for probe_after_ms and the camera does not
  /// answer the probe, or answers that nobody controls it.
  bool silentCameraIsGone() noexcept;
  void updatePacketStats() noexcept;
  TimeNs midExposureHostNs(std::int64_t device_t_ns, TimeNs received_ns) noexcept;
  static void onControlLost(ArvDevice* device, gpointer self);

  const CameraIndex index_;
  const std::string spec_;
  const std::string given_name_;
  AravisCameraSettings settings_;

  // stream_mutex_ keeps close() from releasing the stream under a waiting grab();
  // control_mutex_ does the same for the camera under fireSoftwareTrigger().
  std::mutex stream_mutex_;
  std::mutex control_mutex_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  gulong control_lost_handler_ = 0;
  GvcpProbe probe_;
  TimeNs probe_after_ns_ = 0;
  TimeNs probe_timeout_ns_ = 0;
  // The last frame, packet or probe answer: when the camera last showed it was there.
  TimeNs heard_from_ns_ = 0;
  std::atomic<bool> running_{false};
  std::atomic<bool> lost_{false};
  // reconnect() holds it while it replaces camera_ and stream_; shutDown() waits for it.
  std::mutex reconnect_mutex_;
  std::atomic<bool> shut_down_{false};
  // What open() was given, so that reconnect() opens the same camera the same way.
  AravisDeviceInfo device_;
  AravisOptions options_;

  int bits_per_pixel_ = 8;
  TimeNs exposure_ns_ = 0;
  StreamLossCounter losses_;
  // A restarted camera numbers its blocks from 1 again.
  SequenceContinuation sequences_;
  ClockMapper clock_;
  ClockMapperOptions clock_options_;
  static constexpr guint kNoInfo = std::numeric_limits<guint>::max();
  guint missing_packets_info_ = kNoInfo;
  guint resent_packets_info_ = kNoInfo;

  std::atomic<std::int64_t> frames_{0};
  std::atomic<std::int64_t> dropped_{0};
  std::atomic<std::int64_t> incomplete_{0};
  std::atomic<std::int64_t> missing_packets_{0};
  std::atomic<std::int64_t> resent_packets_{0};
  // Packet counts of the streams before the current one (stream statistics restart with it).
  std::int64_t missing_packets_before_ = 0;
  std::int64_t resent_packets_before_ = 0;
};

void AravisCameraStream::setInteger(const char* feature, int value) {
  ArvError error;
  gint64 lo = 0, hi = 0;
  arv_camera_get_integer_bounds(camera_, feature, &lo, &hi, error.out());
  if (error) refuse(feature, std::to_string(value), "camera refuses it: " + error.message());
  // The fake camera (and some real ones) accept writes outside the bounds they report.
  if (value < lo || value > hi)
    refuse(feature, std::to_string(value),
           "out of the camera's range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  arv_camera_set_integer(camera_, feature, value, error.out());
  if (error) refuse(feature, std::to_string(value), "camera refuses it: " + error.message());
  const gint64 read_back = arv_camera_get_integer(camera_, feature, error.out());
  if (error || read_back != value)
    refuse(feature, std::to_string(value),
           "camera reads back " + std::to_string(read_back) + " " + error.message());
}

void AravisCameraStream::setFloat(const char* feature, double value,
                                  void (*set)(ArvCamera*, double, GError**),
                                  void (*bounds)(ArvCamera*, double*, double*, GError**)) {
  ArvError error;
  double lo = 0.0, hi = 0.0;
  bounds(camera_, &lo, &hi, error.out());
  if (error) refuse(feature, formatValue(value), "camera has no such feature: " + error.message());
  if (!(value >= lo && value <= hi))
    refuse(feature, formatValue(value),
           "out of the camera's range [" + formatValue(lo) + ", " + formatValue(hi) + "]");
  set(camera_, value, error.out());
  if (error) refuse(feature, formatValue(value), "camera refuses it: " + error.message());
}

void AravisCameraStream::setTrigger(const AravisTrigger& trigger) {
  ArvError error;
  if (trigger.mode == AravisTrigger::Mode::kFreeRun) {
    arv_camera_clear_triggers(camera_, error.out());
  } else {
    const std::string source = trigger.mode == AravisTrigger::Mode::kSoftware
                                   ? "Software"
                                   : "Line" + std::to_string(trigger.line);
    arv_camera_set_trigger(camera_, source.c_str(), error.out());
  }
  if (error) refuse("Trigger", toString(trigger), "camera refuses it: " + error.message());
}

void AravisCameraStream::readSettings(const AravisDeviceInfo& device,
                                      const AravisOptions& options) {
  ArvError error;
  settings_.device_id = device.device_id;
  settings_.serial_number = device.serial_number;
  settings_.address = device.address;
  if (settings_.serial_number.empty()) {  // reached by address, not discovered
    settings_.serial_number =
        orEmpty(arv_camera_get_device_serial_number(camera_, error.out()));
    const std::string vendor = orEmpty(arv_camera_get_vendor_name(camera_, error.out()));
    const std::string model = orEmpty(arv_camera_get_model_name(camera_, error.out()));
    // Aravis names discovered GigE cameras vendor-model-serial; do the same.
    if (!vendor.empty() && !settings_.serial_number.empty())
      settings_.device_id = vendor + "-" + model + "-" + settings_.serial_number;
  }
  gint x = 0, y = 0, width = 0, height = 0;
  arv_camera_get_region(camera_, &x, &y, &width, &height, error.out());
  settings_.width_px = width;
  settings_.height_px = height;
  settings_.pixel_format = orEmpty(arv_camera_get_pixel_format_as_string(camera_, error.out()));
  if (arv_camera_is_exposure_time_available(camera_, error.out()))
    settings_.exposure_us = arv_camera_get_exposure_time(camera_, error.out());
  if (arv_camera_is_gain_available(camera_, error.out()))
    settings_.gain_db = arv_camera_get_gain(camera_, error.out());
  if (arv_camera_is_frame_rate_available(camera_, error.out()))
    settings_.frame_rate_hz = arv_camera_get_frame_rate(camera_, error.out());
  if (!std::isfinite(settings_.exposure_us)) settings_.exposure_us = 0.0;
  if (!std::isfinite(settings_.gain_db)) settings_.gain_db = 0.0;
  if (!std::isfinite(settings_.frame_rate_hz)) settings_.frame_rate_hz = 0.0;
  settings_.trigger_known = false;
  if (options.trigger) {
    settings_.trigger = *options.trigger;
    settings_.trigger_known = true;
  } else {
    const std::string mode = orEmpty(arv_camera_get_string(camera_, "TriggerMode", error.out()));
    const std::string source =
        orEmpty(arv_camera_get_string(camera_, "TriggerSource", error.out()));
    if (mode == "Off") {
      settings_.trigger = {AravisTrigger::Mode::kFreeRun, 0};
      settings_.trigger_known = true;
    } else if (mode == "On" && source == "Software") {
      settings_.trigger = {AravisTrigger::Mode::kSoftware, 0};
      settings_.trigger_known = true;
    } else if (mode == "On" && source.rfind("Line", 0) == 0) {
      if (auto parsed = parseAravisTrigger("line:" + source.substr(4))) {
        settings_.trigger = *parsed;
        settings_.trigger_known = true;
      }
    }
  }
}

void AravisCameraStream::createStream(int buffer_count) {
  ArvError error;
  const guint payload = arv_camera_get_payload(camera_, error.out());
  if (error || payload == 0) refuse("PayloadSize", "", "camera reports none: " + error.message());
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, error.out());
  if (stream_ == nullptr)
    throw InputError(spec_, "camera", given_name_, "cannot open its stream: " + error.message());
  for (int i = 0; i < buffer_count; ++i)
    arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
  const guint infos = arv_stream_get_n_infos(stream_);
  for (guint i = 0; i < infos; ++i) {
    const std::string info = orEmpty(arv_stream_get_info_name(stream_, i));
    if (info == "n_missing_packets") missing_packets_info_ = i;
    if (info == "n_resent_packets") resent_packets_info_ = i;
  }
}

void AravisCameraStream::open(const AravisDeviceInfo& device, const AravisOptions& options) {
  close();
  settings_ = {};
  device_ = device;
  options_ = options;
  ArvError error;
  ArvCamera* camera = arv_camera_new(device.device_id.c_str(), error.out());
  if (camera == nullptr)
    throw InputError(spec_, "camera", given_name_,
                     "cannot open " + device.device_id + ": " + error.message());
  {
    std::lock_guard lock(control_mutex_);
    camera_ = camera;
  }
  try {
    if (options.packet_size_bytes && arv_camera_is_gv_device(camera_)) {
      arv_camera_gv_set_packet_size(camera_, *options.packet_size_bytes, error.out());
      if (error)
        refuse("GevSCPSPacketSize", std::to_string(*options.packet_size_bytes),
               "camera refuses it: " + error.message());
    }
    if (options.width_px) setInteger("Width", *options.width_px);
    if (options.height_px) setInteger("Height", *options.height_px);
    if (options.pixel_format) {
      arv_camera_set_pixel_format_from_string(camera_, options.pixel_format->c_str(),
                                              error.out());
      if (error) refuse("PixelFormat", *options.pixel_format, "camera refuses it: " + error.message());
    }
    const ArvPixelFormat format = arv_camera_get_pixel_format(camera_, error.out());
    bits_per_pixel_ = monoBits(format);
    if (bits_per_pixel_ == 0)
      refuse("PixelFormat", orEmpty(arv_camera_get_pixel_format_as_string(camera_, error.out())),
             "fingertrack reads Mono8, Mono10, Mono12, Mono14 or Mono16; set pixel_format");
    if (options.exposure_us) {
      if (arv_camera_is_exposure_auto_available(camera_, error.out()))
        arv_camera_set_exposure_time_auto(camera_, ARV_AUTO_OFF, error.out());
      setFloat("ExposureTime", *options.exposure_us, arv_camera_set_exposure_time,
               arv_camera_get_exposure_time_bounds);
    }
    if (options.gain_db) {
      if (arv_camera_is_gain_auto_available(camera_, error.out()))
        arv_camera_set_gain_auto(camera_, ARV_AUTO_OFF, error.out());
      setFloat("Gain", *options.gain_db, arv_camera_set_gain, arv_camera_get_gain_bounds);
    }
    // Before the trigger: Aravis turns triggers off when it sets a frame rate.
    if (options.frame_rate_hz)
      setFloat("AcquisitionFrameRate", *options.frame_rate_hz, arv_camera_set_frame_rate,
               arv_camera_get_frame_rate_bounds);
    if (options.trigger) setTrigger(*options.trigger);
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, error.out());
    if (error) refuse("AcquisitionMode", "Continuous", "camera refuses it: " + error.message());
    readSettings(device, options);
    exposure_ns_ = static_cast<TimeNs>(std::llround(settings_.exposure_us * 1000.0));
    clock_options_ = options.clock;
    createStream(options.buffer_count);
    openProbe();
  } catch (...) {
    close();
    throw;
  }
  control_lost_handler_ = g_signal_connect_data(
      arv_camera_get_device(camera_), "control-lost",
      reinterpret_cast<GCallback>(&AravisCameraStream::onControlLost), this, nullptr,
      GConnectFlags{});
}

void AravisCameraStream::openProbe() {
  probe_after_ns_ = static_cast<TimeNs>(options_.probe_after_ms * 1e6);
  probe_timeout_ns_ = static_cast<TimeNs>(options_.probe_timeout_ms * 1e6);
  if (probe_after_ns_ == 0 || !arv_camera_is_gv_device(camera_)) return;
  ArvGvDevice* device = ARV_GV_DEVICE(arv_camera_get_device(camera_));
  const std::uint32_t camera_ip = ipv4Of(arv_gv_device_get_device_address(device));
  // Without a socket the camera is still watched by Aravis's heartbeat, only later.
  if (camera_ip != 0) probe_.open(ipv4Of(arv_gv_device_get_interface_address(device)), camera_ip);
}

bool AravisCameraStream::silentCameraIsGone() noexcept {
  if (!probe_.isOpen() || monotonicNowNs() - heard_from_ns_ < probe_after_ns_) return false;
  if (probe_.askControl(probe_timeout_ns_, options_.probe_attempts) != GvcpProbe::Answer::kControlled) return true;
  heard_from_ns_ = monotonicNowNs();
  return false;
}

void AravisCameraStream::onControlLost(ArvDevice*, gpointer self) {
  static_cast<AravisCameraStream*>(self)->lost_ = true;
}

void AravisCameraStream::startAcquisition(bool resumed) {
  losses_ = {};
  // A camera that comes back may have restarted its clock.
  clock_ = ClockMapper(clock_options_);
  if (resumed) sequences_.resume();
  if (!resumed) {
    sequences_ = {};
    frames_ = dropped_ = incomplete_ = missing_packets_ = resent_packets_ = 0;
    missing_packets_before_ = resent_packets_before_ = 0;
    shut_down_ = false;
  }
  lost_ = false;
  heard_from_ns_ = monotonicNowNs();
  ArvError error;
  arv_camera_start_acquisition(camera_, error.out());
  if (error)
    throw InputError(spec_, "camera", given_name_,
                     "cannot start acquisition: " + error.message());
  running_ = true;
}

void AravisCameraStream::shutDown() noexcept {
  shut_down_ = true;
  std::lock_guard lock(reconnect_mutex_);
  close();
}

bool AravisCameraStream::reconnect() noexcept {
  std::lock_guard lock(reconnect_mutex_);
  if (shut_down_) return false;
  close();
  missing_packets_before_ = missing_packets_;
  resent_packets_before_ = resent_packets_;
  // Aravis keeps one device list per process; two capture threads must not update it at once.
  static std::mutex open_mutex;
  try {
    std::lock_guard open_lock(open_mutex);
    open(device_, options_);
    startAcquisition(true);
  } catch (...) {
    // Still away (the GigE Vision connection timed out) or not ready: try again later.
    close();
    return false;
  }
  return true;
}

void AravisCameraStream::close() noexcept {
  running_ = false;
  std::lock_guard stream_lock(stream_mutex_);
  std::lock_guard control_lock(control_mutex_);
  // A camera whose control channel is gone cannot answer; asking it would only wait out the
  // GigE Vision timeouts (tens of seconds) before a lost rig lets the daemon exit.
  if (camera_ != nullptr && !lost_) {
    ArvError error;
    arv_camera_stop_acquisition(camera_, error.out());
  }
  probe_.close();
  if (stream_ != nullptr) {
    updatePacketStats();
    g_object_unref(stream_);  // frees the buffers of both queues
    stream_ = nullptr;
  }
  if (camera_ != nullptr) {
    if (control_lost_handler_ != 0)
      g_signal_handler_disconnect(arv_camera_get_device(camera_), control_lost_handler_);
    control_lost_handler_ = 0;
    g_object_unref(camera_);  // releases the GigE Vision control channel
    camera_ = nullptr;
  }
}

bool AravisCameraStream::softwareTrigger() noexcept {
  std::lock_guard lock(control_mutex_);
  if (camera_ == nullptr || !running_) return false;
  ArvError error;
  arv_camera_software_trigger(camera_, error.out());
  return !error;
}

void AravisCameraStream::updatePacketStats() noexcept {
  if (missing_packets_info_ != kNoInfo)
    missing_packets_ = missing_packets_before_ + static_cast<std::int64_t>(
        arv_stream_get_info_uint64(stream_, missing_packets_info_));
  if (resent_packets_info_ != kNoInfo)
    resent_packets_ = resent_packets_before_ + static_cast<std::int64_t>(
        arv_stream_get_info_uint64(stream_, resent_packets_info_));
}

GrabStatus AravisCameraStream::grab(CameraFrame& frame, TimeNs timeout_ns) noexcept {
  if (!running_) return GrabStatus::kDeviceLost;
  std::lock_guard lock(stream_mutex_);
  if (stream_ == nullptr || !running_) return GrabStatus::kDeviceLost;
  const TimeNs deadline_ns = monotonicNowNs() + timeout_ns;
  while (true) {
    if (silentCameraIsGone()) lost_ = true;
    if (lost_) return GrabStatus::kDeviceLost;
    const TimeNs now_ns = monotonicNowNs();
    if (now_ns >= deadline_ns) return GrabStatus::kTimeout;
    // Wakes up when the probe is due, if that comes before the caller's deadline.
    const TimeNs wait_ns = probe_.isOpen() ? std::min(deadline_ns, heard_from_ns_ + probe_after_ns_) - now_ns
                                           : deadline_ns - now_ns;
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(
        stream_, static_cast<guint64>(std::max<TimeNs>(wait_ns / 1000, 1)));
    if (buffer == nullptr) {
      updatePacketStats();
      continue;
    }
    // Aravis hands back buffers it never filled (seen at the start of a stream on a loaded
    // machine, frame id 0): no frame, no loss, and no sign of life from the camera.
    if (arv_buffer_get_status(buffer) == ARV_BUFFER_STATUS_CLEARED) {
      arv_stream_push_buffer(stream_, buffer);
      continue;
    }
    const TimeNs arrival_t_ns = monotonicNowNs();
    heard_from_ns_ = arrival_t_ns;

    bool complete = arv_buffer_get_status(buffer) == ARV_BUFFER_STATUS_SUCCESS;
    if (complete) {
      size_t size = 0;
      const void* data = arv_buffer_get_image_data(buffer, &size);
      const int width = arv_buffer_get_image_width(buffer);
      const int height = arv_buffer_get_image_height(buffer);
      const int bits = monoBits(arv_buffer_get_image_pixel_format(buffer));
      gint x_padding = 0, y_padding = 0;
      arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
      const std::ptrdiff_t stride =
          static_cast<std::ptrdiff_t>(width) * (bits > 8 ? 2 : 1) + x_padding;
      complete = bits != 0 && copyMonoToGrey8(data, size, width, height, stride, bits, frame.image);
    }
    if (!complete) {
      ++incomplete_;
      losses_.incomplete();
      arv_stream_push_buffer(stream_, buffer);
      continue;
    }
    frame.camera = index_;
    const guint64 device_ns = arv_buffer_get_timestamp(buffer);
    frame.device_t_ns = device_ns == 0 ? kNoDeviceTime : static_cast<std::int64_t>(device_ns);
    frame.arrival_t_ns = arrival_t_ns;
    frame.t_ns = midExposureHostNs(
        frame.device_t_ns, receivedHostNs(arv_buffer_get_system_timestamp(buffer), arrival_t_ns));
    const StreamLossCounter::Delivered delivered = losses_.complete(arv_buffer_get_frame_id(buffer));
    dropped_ += delivered.never_arrived;
    frame.sequence = sequences_.next(delivered.sequence, frame.t_ns);
    frame.dropped_before = delivered.lost_before;
    arv_stream_push_buffer(stream_, buffer);
    ++frames_;
    updatePacketStats();
    return GrabStatus::kFrame;
  }
}

/// The one place a frame gets its time on the run's clock. The ClockMapper follows the lower
/// envelope of (device time, reception) pairs, which takes the transport jitter out; the
/// envelope less min_latency_ns is the end of the exposure, half an exposure after its middle.
/// Without a device timestamp the frame's own reception has to do.
TimeNs AravisCameraStream::midExposureHostNs(std::int64_t device_t_ns,
                                             TimeNs received_ns) noexcept {
  if (device_t_ns == kNoDeviceTime) return received_ns - exposure_ns_ / 2;
  clock_.observe(device_t_ns, received_ns);
  // A fit a little above this very reception cannot be right: the frame was here by then.
  return std::min(clock_.toHost(device_t_ns), received_ns) - exposure_ns_ / 2;
}

CameraStats AravisCameraStream::stats() const noexcept {
  CameraStats s;
  s.frames = frames_;
  s.dropped = dropped_;
  s.incomplete = incomplete_;
  s.missing_packets = missing_packets_;
  s.resent_packets = resent_packets_;
  return s;
}

}  // namespace

struct AravisSource::Impl {
  std::string spec;
  std::vector<std::string> names;
  AravisOptions options;
  std::vector<std::unique_ptr<AravisCameraStream>> cameras;
  TimeNs wall_offset_ns = 0;
};

AravisSource::AravisSource(std::vector<std::string> camera_names, AravisOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->spec = "aravis:";
  for (std::size_t i = 0; i < camera_names.size(); ++i)
    impl_->spec += (i == 0 ? "" : ",") + camera_names[i];
  if (camera_names.empty())
    throw InputError(impl_->spec, "camera", "", "name at least one camera");
  throwIfInvalid(impl_->spec, options.validate());
  for (std::size_t i = 0; i < camera_names.size(); ++i)
    impl_->cameras.push_back(std::make_unique<AravisCameraStream>(static_cast<CameraIndex>(i),
                                                                  impl_->spec, camera_names[i]));
  impl_->names = std::move(camera_names);
  impl_->options = std::move(options);
}

AravisSource::~AravisSource() { stop(); }

int AravisSource::cameraCount() const { return static_cast<int>(impl_->cameras.size()); }

CameraStream& AravisSource::camera(CameraIndex index) {
  return *impl_->cameras.at(static_cast<std::size_t>(index));
}

TimeNs AravisSource::wallOffsetNs() const { return impl_->wall_offset_ns; }

const AravisCameraSettings& AravisSource::settings(CameraIndex index) const {
  return impl_->cameras.at(static_cast<std::size_t>(index))->settings();
}

const std::string& AravisSource::spec() const { return impl_->spec; }

void AravisSource::start() {
  stop();
  const std::vector<AravisDeviceInfo> devices = discoverAravisDevices();
  std::vector<AravisDeviceInfo> resolved;
  for (const std::string& name : impl_->names) {
    AravisDeviceInfo device = resolveCamera(impl_->spec, name, devices);
    for (std::size_t j = 0; j < resolved.size(); ++j)
      if (resolved[j].device_id == device.device_id)
        throw InputError(impl_->spec, "camera", name,
                         "names the same camera as " + impl_->names[j]);
    resolved.push_back(std::move(device));
  }
  try {
    for (std::size_t i = 0; i < resolved.size(); ++i)
      impl_->cameras[i]->open(resolved[i], impl_->options);
    for (auto& camera : impl_->cameras) camera->startAcquisition(false);
  } catch (...) {
    stop();
    throw;
  }
  impl_->wall_offset_ns = wallMinusMonotonicNs();
}

void AravisSource::stop() noexcept {
  for (auto& camera : impl_->cameras) camera->shutDown();
}

bool AravisSource::fireSoftwareTrigger() noexcept {
  bool all = true;
  for (auto& camera : impl_->cameras) all = camera->softwareTrigger() && all;
  return all;
}

std::unique_ptr<AravisSource> openAravisSource(const std::vector<std::string>& camera_names,
                                               const AravisOptions& options) {
  return std::make_unique<AravisSource>(camera_names, options);
}

}  // namespace fingertrack
