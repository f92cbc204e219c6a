#include "serve.hpp"

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::sim {

namespace {

volatile std::sig_atomic_t g_stop = 0;

void onStopSignal(int) { g_stop = 1; }

void parseResolution(const std::string& text, VirtualRigOptions& rig) {
  int width = 0, height = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%dx%d%c", &width, &height, &extra) != 2)
    throw InputError("command line", "--resolution", text, "must be WIDTHxHEIGHT, e.g. 1280x1024");
  rig.width_px = width;
  rig.height_px = height;
}

/// The receive buffer a GigE Vision host needs: the kernel drops a frame's packets that arrive
/// while the receiving thread is away and the socket is full.
void adviseReceiveBuffer(const VirtualRigOptions& rig) {
  std::ifstream in("/proc/sys/net/core/rmem_max");
  long rmem_max = 0;
  in >> rmem_max;
  const long frame_bytes = static_cast<long>(rig.width_px) * rig.height_px;
  if (rmem_max > 0 && rmem_max < 2 * frame_bytes)
    std::printf("note: net.core.rmem_max is %ld bytes, less than two frames (%ld); raise it as for "
                "a real GigE camera: sysctl -w net.core.rmem_max=33554432\n",
                rmem_max, 2 * frame_bytes);
}

std::string joined(const std::vector<std::string>& parts) {
  std::string text;
  for (const std::string& p : parts) text += (text.empty() ? "" : ",") + p;
  return text;
}

}  // namespace

CLI::App* addServeCommand(CLI::App& app, ServeOptions& o) {
  CLI::App* serve = app.add_subcommand(
      "serve", "serve a scenario as two GigE Vision cameras (Aravis fake cameras) for fingertrackd");
  serve->add_option("--scenario", o.rig.scenario, "scenario name (default: chess)");
  serve->add_option("--width", o.rig.width_px, "image width, px (default 1280)");
  serve->add_option("--height", o.rig.height_px, "image height, px (default 1024)");
  serve->add_option("--resolution", o.resolution, "WIDTHxHEIGHT instead of --width/--height");
  serve->add_option("--fps", o.rig.fps_hz, "frame rate, Hz (default 100)");
  serve->add_option("--trigger", o.trigger, "free (free run, default) or software");
  serve->add_option("--packet-loss", o.rig.packet_loss,
                    "share of GVSP packets each camera drops, e.g. 0.01 (default 0)");
  serve->add_option("--interfaces", o.rig.interfaces, "camera addresses (default 127.0.0.1,127.0.0.2)")
      ->delimiter(',');
  serve->add_option("--serials", o.rig.serials, "camera serial numbers (default FT_RIG0,FT_RIG1)")
      ->delimiter(',');
  serve->add_option("--packet-size", o.rig.packet_size_bytes, "GevSCPSPacketSize, bytes (default 8192)");
  serve->add_option("--ring", o.rig.ring_frames, "frame sets rendered ahead (default 32)");
  serve->add_flag("--realtime", o.rig.realtime_serving,
                  "the cameras' serving threads run SCHED_FIFO (root), not nice -10");
  serve->add_option("--seed", o.rig.seed, "random seed (default: the scenario's)");
  serve->add_option("--out", o.out_dir, "directory for calibration.yaml, glove.yaml, fingertrackd.yaml (default .)");
  serve->add_option("--truth", o.truth_file, "ground truth of the served frames (default OUT/truth.csv)");
  serve->add_option("--seconds", o.seconds, "stop after this long, s (default: until SIGINT/SIGTERM)")
      ->check(CLI::Range(0.0, 1e7));
  return serve;
}

void runServe(ServeOptions o) {
  if (!o.resolution.empty()) parseResolution(o.resolution, o.rig);
  o.rig.trigger = parseRigTrigger(o.trigger, "command line", "--trigger");
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) throw InputError("command line", "--out", o.out_dir, "cannot create directory: " + ec.message());
  const fs::path out(o.out_dir);
  const std::string truth_file = o.truth_file.empty() ? (out / "truth.csv").string() : o.truth_file;

  VirtualRig rig(o.rig);
  rig.writeCalibration((out / "calibration.yaml").string(), (out / "glove.yaml").string());
  rig.writeDaemonConfig((out / "fingertrackd.yaml").string());
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  rig.start();

  const VirtualRigOptions& r = rig.options();
  std::printf("fingertrack-sim serve: %s at %.3f fps, %dx%d Mono8, trigger %s, packet loss %.2f %%, "
              "cameras %s on %s\n",
              r.scenario.c_str(), 1e9 / static_cast<double>(rig.periodNs()), r.width_px, r.height_px,
              o.trigger.c_str(), 100.0 * r.packet_loss, joined(r.serials).c_str(),
              joined(r.interfaces).c_str());
  adviseReceiveBuffer(r);
  std::printf("connect: fingertrackd --source aravis:%s --calibration %s --glove %s --config %s\n",
              joined(r.serials).c_str(), (out / "calibration.yaml").c_str(), (out / "glove.yaml").c_str(),
              (out / "fingertrackd.yaml").c_str());
  std::printf("serving\n");
  std::fflush(stdout);

  const auto start = std::chrono::steady_clock::now();
  while (g_stop == 0 &&
         (o.seconds <= 0.0 ||
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < o.seconds))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  // Stats while the cameras exist: the packet size is the one the client set.
  std::vector<VirtualCameraStats> stats;
  for (CameraIndex c = 0; c < 2; ++c) stats.push_back(rig.stats(c));
  rig.stop();
  rig.writeTruth(truth_file);
  for (CameraIndex c = 0; c < 2; ++c) {
    const VirtualCameraStats& s = stats[static_cast<std::size_t>(c)];
    std::printf("camera %d %s: %lld frames, %lld frame instants missed, %lld woken late, %lld waited for "
                "rendering, %lld rendered late, %lld at a wrong size, packet size %d\n",
                c, r.serials[static_cast<std::size_t>(c)].c_str(), static_cast<long long>(s.frames),
                static_cast<long long>(s.missed_instants), static_cast<long long>(s.wakeups),
                static_cast<long long>(s.render_waits), static_cast<long long>(s.late_renders),
                static_cast<long long>(s.size_mismatches), s.packet_size_bytes);
  }
  std::printf("truth: %lld frames in %s\n", static_cast<long long>(rig.lastIndexServed() + 1),
              truth_file.c_str());
}

}  // namespace fingertrack::sim
