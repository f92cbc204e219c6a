#include "rig_bench.hpp"

#include <lcm/lcm.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "fingertrack/blobs_t.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/evaluation/accuracy.hpp"
#include "fingertrack/pose_t.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/publish/recorded_blobs.hpp"
#include "fingertrack/status_t.hpp"

namespace fingertrack::bench {
namespace {

std::int64_t wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Every pose's frame (sequence − 1 = served frame) and receipt time, and the last status, read
/// on a thread of its own so the socket always has a reader.
class RigSubscriber {
 public:
  RigSubscriber(const std::string& url, std::size_t expected_poses) {
    lcm_ = lcm_create(url.c_str());
    if (lcm_ == nullptr) throw InputError("rig bench", "lcm_url", url, "the subscriber cannot open it");
    received_.reserve(expected_poses + expected_poses / 4 + 16);
    lcm_subscription_t* poses = lcm_subscribe(lcm_, kPoseChannel, &RigSubscriber::onPose, this);
    lcm_subscription_t* status = lcm_subscribe(lcm_, kStatusChannel, &RigSubscriber::onStatus, this);
    lcm_subscription_set_queue_capacity(poses, 0);
    lcm_subscription_set_queue_capacity(status, 0);
    thread_ = std::thread([this] {
      while (!stop_.load()) lcm_handle_timeout(lcm_, 20);
    });
  }
  ~RigSubscriber() {
    finish();
    lcm_destroy(lcm_);
  }
  RigSubscriber(const RigSubscriber&) = delete;
  RigSubscriber& operator=(const RigSubscriber&) = delete;

  void finish() {
    if (!thread_.joinable()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    stop_ = true;
    thread_.join();
  }
  struct Pose {
    std::int64_t index;
    std::int64_t received_ns;
  };
  const std::vector<Pose>& poses() const { return received_; }
  const status_t& status() const { return status_; }
  bool haveStatus() const { return have_status_; }

 private:
  static void onPose(const lcm_recv_buf_t* buffer, const char*, void* user) {
    const std::int64_t now = wallNowNs();
    auto* self = static_cast<RigSubscriber*>(user);
    if (self->pose_.decode(buffer->data, 0, static_cast<int>(buffer->data_size)) < 0) return;
    self->received_.push_back({self->pose_.sequence - 1, now});
  }
  static void onStatus(const lcm_recv_buf_t* buffer, const char*, void* user) {
    auto* self = static_cast<RigSubscriber*>(user);
    if (self->status_.decode(buffer->data, 0, static_cast<int>(buffer->data_size)) >= 0) self->have_status_ = true;
  }

  lcm_t* lcm_ = nullptr;
  pose_t pose_{};
  status_t status_{};
  bool have_status_ = false;
  std::vector<Pose> received_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// Sets recorded by the daemon whose cameras' frames are not the same served frame.
void checkPairing(const std::string& record_file, RigBenchResult& r) {
  forEachRecordedBlobs(record_file, [&r](const blobs_t& blobs) {
    if (blobs.camera_count == 2) {
      ++r.sets_checked;
      // Equal block ids are the same served frame, hence the same device timestamp.
      r.sets_mispaired += blobs.cameras[0].sequence != blobs.cameras[1].sequence ? 1 : 0;
    }
    return true;
  });
}

}  // namespace

RigBenchResult runRigBench(const RigBenchOptions& options) {
  if (!(options.seconds >= 1.0 && options.seconds <= 3600.0))
    throw InputError("command line", "--seconds", formatValue(options.seconds), "must be in [1, 3600]");
  if (std::system("ip addr add 127.0.0.2/8 dev lo 2>/dev/null || ip addr show dev lo | grep -q 127.0.0.2") != 0)
    throw InputError("rig bench", "interfaces", "127.0.0.2", "cannot be added to the private namespace's lo");
  RigBenchResult r;
  r.options = options;
  VirtualRigOptions rig_options = options.rig;
  rig_options.record_served = static_cast<std::int64_t>((options.seconds + 10.0) * rig_options.fps_hz);
  VirtualRig rig(rig_options);

  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("ft_rig_bench_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  rig.writeCalibration((dir / "calibration.yaml").string(), (dir / "glove.yaml").string());

  DaemonConfig config;
  config.source = "aravis:" + rig_options.serials[0] + "," + rig_options.serials[1];
  config.calibration_file = (dir / "calibration.yaml").string();
  config.glove_file = (dir / "glove.yaml").string();
  // What fingertrack-sim serve writes into its fingertrackd.yaml.
  const VirtualRigDaemonSettings settings = rig.daemonSettings();
  config.aravis.packet_size_bytes = settings.packet_size_bytes;
  config.aravis.buffer_count = settings.buffer_count;
  config.pair_tolerance_ms = settings.pair_tolerance_ms;
  config.pair_clock = settings.pair_clock;
  if (settings.software_trigger) {
    config.aravis_trigger = "software";
    config.aravis_software_trigger_hz = settings.software_trigger_hz;
  }
  config.record_file = (dir / "record.lcmlog").string();
  config.run_seconds = options.seconds;

  rig.start();
  std::vector<VirtualCameraStats> rig_stats(2);
  DaemonStats daemon_stats;
  {
    Daemon daemon(config);
    RigSubscriber subscriber(config.lcm_url, static_cast<std::size_t>(options.seconds * rig_options.fps_hz));
    const std::atomic<bool> stop{false};
    daemon.run(stop, false);
    daemon_stats = daemon.stats();
    subscriber.finish();
    for (CameraIndex c = 0; c < 2; ++c) rig_stats[static_cast<std::size_t>(c)] = rig.stats(c);
    rig.stop();

    double load[1] = {0.0};
    if (getloadavg(load, 1) == 1) r.load_average_1min = load[0];
    const auto& poses = subscriber.poses();
    r.poses = static_cast<std::int64_t>(poses.size());
    std::vector<double> latency_us;
    latency_us.reserve(poses.size());
    std::vector<std::uint8_t> tracked(static_cast<std::size_t>(rig_options.record_served), 0);
    for (const RigSubscriber::Pose& p : poses) {
      latency_us.push_back(1e-3 * static_cast<double>(p.received_ns - rig.deviceTimeNs(p.index)));
      if (p.index >= 0 && p.index < rig_options.record_served) tracked[static_cast<std::size_t>(p.index)] = 1;
    }
    if (!latency_us.empty()) {
      r.latency_max_us = *std::max_element(latency_us.begin(), latency_us.end());
      const evaluation::Percentiles p = evaluation::percentiles(std::move(latency_us));
      r.latency_p50_us = p.p50;
      r.latency_p99_us = p.p99;
    }
    if (!poses.empty()) {
      for (std::int64_t k = poses.front().index; k <= poses.back().index; ++k) {
        if (!rig.served(0, k) || !rig.served(1, k)) continue;
        ++r.pairable;
        r.pairs_lost += tracked[static_cast<std::size_t>(k)] != 0 ? 0 : 1;
      }
    }
    const std::int64_t instants = rig.lastIndexServed() + 1;
    r.fps_served = static_cast<double>(rig_stats[0].frames + rig_stats[1].frames) / 2.0 /
                   (static_cast<double>(std::max<std::int64_t>(instants, 1)) * 1e-9 * static_cast<double>(rig.periodNs())) ;
    for (int c = 0; c < 2; ++c) {
      RigCameraResult& cam = r.cameras[c];
      const VirtualCameraStats& s = rig_stats[static_cast<std::size_t>(c)];
      cam.instants = instants;
      cam.served = s.frames;
      cam.missed_instants = s.missed_instants;
      cam.packet_size_bytes = s.packet_size_bytes;
      if (subscriber.haveStatus() && subscriber.status().camera_count == 2) {
        const status_t& st = subscriber.status();
        cam.received = st.frames_received[static_cast<std::size_t>(c)];
        cam.dropped = st.frames_dropped[static_cast<std::size_t>(c)];
        cam.incomplete = st.incomplete[static_cast<std::size_t>(c)];
        cam.missing_packets = st.missing_packets[static_cast<std::size_t>(c)];
      }
      cam.loss_pct = instants > 0 ? 100.0 * static_cast<double>(instants - cam.received) / static_cast<double>(instants) : 0.0;
    }
  }
  r.sets_dropped = daemon_stats.sets_dropped;
  r.frames_unpaired = daemon_stats.frames_unpaired;
  r.pool_exhausted = daemon_stats.pool_exhausted;
  r.daemon_latency_p50_us = daemon_stats.latency_p50_us;
  r.daemon_latency_p99_us = daemon_stats.latency_p99_us;
  checkPairing(config.record_file, r);
  fs::remove_all(dir);
  return r;
}

std::string rigBenchTable(const RigBenchResult& r) {
  const VirtualRigOptions& o = r.options.rig;
  std::ostringstream out;
  char line[512];
  std::snprintf(line, sizeof line,
                "virtual rig: %s, %d x %d Mono8 at %.1f fps for %.0f s, packet size %d, packet loss %.2f %%, "
                "serving threads %s, load average %.1f\n",
                o.scenario.c_str(), o.width_px, o.height_px, o.fps_hz, r.options.seconds, o.packet_size_bytes,
                100.0 * o.packet_loss, o.realtime_serving ? "SCHED_FIFO" : "nice -10", r.load_average_1min);
  out << line;
  std::snprintf(line, sizeof line, "served: %.2f frames per second per camera on average\n", r.fps_served);
  out << line;
  for (int c = 0; c < 2; ++c) {
    const RigCameraResult& cam = r.cameras[c];
    std::snprintf(line, sizeof line,
                  "camera %d: %lld instants, %lld served (%lld instants missed by the serving thread), "
                  "%lld received, %lld dropped, %lld incomplete, %lld packets missing; camera-side loss "
                  "%.3f %%; packet size in use %d\n",
                  c, static_cast<long long>(cam.instants), static_cast<long long>(cam.served),
                  static_cast<long long>(cam.missed_instants), static_cast<long long>(cam.received),
                  static_cast<long long>(cam.dropped), static_cast<long long>(cam.incomplete),
                  static_cast<long long>(cam.missing_packets), cam.loss_pct, cam.packet_size_bytes);
    out << line;
  }
  std::snprintf(line, sizeof line,
                "daemon: %lld poses; %lld pairable frames (both cameras served), %lld lost inside the "
                "daemon; queue dropped %lld sets, %lld frames unpaired, pool exhausted %lld\n",
                static_cast<long long>(r.poses), static_cast<long long>(r.pairable),
                static_cast<long long>(r.pairs_lost), static_cast<long long>(r.sets_dropped),
                static_cast<long long>(r.frames_unpaired), static_cast<long long>(r.pool_exhausted));
  out << line;
  std::snprintf(line, sizeof line, "pairing: %lld recorded sets, %lld with frames of different device timestamps\n",
                static_cast<long long>(r.sets_checked), static_cast<long long>(r.sets_mispaired));
  out << line;
  std::snprintf(line, sizeof line,
                "latency device timestamp -> pose received: p50 %.0f us, p99 %.0f us, max %.0f us "
                "(daemon: pair complete -> published p50 %.0f us, p99 %.0f us)\n",
                r.latency_p50_us, r.latency_p99_us, r.latency_max_us, r.daemon_latency_p50_us,
                r.daemon_latency_p99_us);
  out << line;
  return out.str();
}

std::string rigBenchJson(const RigBenchResult& r, const std::string& machine) {
  const VirtualRigOptions& o = r.options.rig;
  std::ostringstream out;
  out << "{\n  \"machine\": \"" << machine << "\",\n  \"scenario\": \"" << o.scenario << "\",\n  \"width_px\": "
      << o.width_px << ",\n  \"height_px\": " << o.height_px << ",\n  \"fps_hz\": " << o.fps_hz
      << ",\n  \"seconds\": " << r.options.seconds << ",\n  \"packet_size_bytes\": " << o.packet_size_bytes
      << ",\n  \"packet_loss\": " << o.packet_loss << ",\n  \"realtime_serving\": "
      << (o.realtime_serving ? "true" : "false") << ",\n  \"load_average_1min\": " << r.load_average_1min
      << ",\n  \"fps_served\": " << r.fps_served << ",\n  \"cameras\": [";
  for (int c = 0; c < 2; ++c) {
    const RigCameraResult& cam = r.cameras[c];
    out << (c == 0 ? "" : ",") << "\n    {\"instants\": " << cam.instants << ", \"served\": " << cam.served
        << ", \"missed_instants\": " << cam.missed_instants << ", \"received\": " << cam.received
        << ", \"dropped\": " << cam.dropped << ", \"incomplete\": " << cam.incomplete
        << ", \"missing_packets\": " << cam.missing_packets << ", \"loss_pct\": " << cam.loss_pct
        << ", \"packet_size_bytes\": " << cam.packet_size_bytes << "}";
  }
  out << "\n  ],\n  \"poses\": " << r.poses << ",\n  \"pairable\": " << r.pairable << ",\n  \"pairs_lost\": "
      << r.pairs_lost << ",\n  \"sets_dropped\": " << r.sets_dropped << ",\n  \"frames_unpaired\": "
      << r.frames_unpaired << ",\n  \"pool_exhausted\": " << r.pool_exhausted << ",\n  \"sets_checked\": "
      << r.sets_checked << ",\n  \"sets_mispaired\": " << r.sets_mispaired << ",\n  \"latency_p50_us\": "
      << r.latency_p50_us << ",\n  \"latency_p99_us\": " << r.latency_p99_us << ",\n  \"latency_max_us\": "
      << r.latency_max_us << ",\n  \"daemon_latency_p50_us\": " << r.daemon_latency_p50_us
      << ",\n  \"daemon_latency_p99_us\": " << r.daemon_latency_p99_us << "\n}\n";
  return out.str();
}

}  // namespace fingertrack::bench
