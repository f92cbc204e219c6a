// fingertrack-view: the live picture users debug a rig with (docs/viewer.md). An LCM client of
// fingertrackd: both cameras' debug images with the blobs, the epipolar curves of a selected
// blob, the identified chain p0..p3 and the fingertip, tracking and grab state, fps, latency.
// An OpenCV highgui (Qt) window; --screenshot writes the picture and exits, for headless use.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/viewer/view.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::viewer;

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

constexpr const char* kWindow = "fingertrack-view";

TimeNs hostNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t wallNowUtime() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

struct Subscriber {
  ViewerState state;
  bool changed = false;

  void onImage(const lcm::ReceiveBuffer*, const std::string&, const debug_image_t* image) {
    state.addDebugImage(*image);
    changed = true;
  }
  void onPose(const lcm::ReceiveBuffer*, const std::string&, const pose_t* pose) {
    state.addPose(*pose, hostNowNs(), wallNowUtime());
    changed = true;
  }
  void onGrab(const lcm::ReceiveBuffer*, const std::string&, const grab_event_t* event) {
    state.addGrab(*event);
    changed = true;
  }
  void onStatus(const lcm::ReceiveBuffer*, const std::string&, const status_t* status) {
    state.addStatus(*status);
    changed = true;
  }
  void onBlobs(const lcm::ReceiveBuffer*, const std::string&, const blobs_t* blobs) {
    state.addBlobs(*blobs);
    changed = true;
  }
};

/// Mouse: a click selects the nearest blob of the panel it falls into.
struct Interaction {
  Subscriber* subscriber = nullptr;
  ViewOptions options;
  Selection selection;
  bool changed = false;
};

void onMouse(int event, int x, int y, int, void* user) {
  if (event != cv::EVENT_LBUTTONDOWN) return;
  auto& interaction = *static_cast<Interaction*>(user);
  const ViewerState& state = interaction.subscriber->state;
  const std::optional<std::int64_t> sequence = state.completeImageSequence();
  if (!sequence) return;
  const std::vector<PanelLayout> panels = panelLayouts(state, interaction.options);
  const cv::Point2d click(x, y);
  for (CameraIndex c = 0; c < static_cast<CameraIndex>(panels.size()); ++c) {
    if (!panels[static_cast<std::size_t>(c)].contains(click)) continue;
    const Vec2 at = panels[static_cast<std::size_t>(c)].toCamera(click);
    const std::vector<Vec2> blobs = state.blobCentroids(*sequence, c);
    double best = 1e300;
    for (std::size_t i = 0; i < blobs.size(); ++i) {
      if ((blobs[i] - at).norm() >= best) continue;
      best = (blobs[i] - at).norm();
      interaction.selection = {c, static_cast<int>(i)};
      interaction.changed = true;
    }
  }
}

Selection parseSelection(const std::string& text) {
  const auto colon = text.find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument("no colon");
    std::size_t end_camera = 0, end_blob = 0;
    const Selection selection{std::stoi(text.substr(0, colon), &end_camera), std::stoi(text.substr(colon + 1), &end_blob)};
    if (end_camera != colon || end_blob != text.size() - colon - 1 || selection.camera < 0 || selection.blob < 0)
      throw std::invalid_argument("trailing");
    return selection;
  } catch (const std::exception&) {
    throw InputError("command line", "--select", text, "must be CAMERA:BLOB, two indices >= 0, e.g. 0:2");
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-view: live view of fingertrackd's cameras, blobs, chain and pose (LCM client)"};
  // Debug images come in bursts of several datagrams each: room for them in the socket.
  std::string url = std::string(kDefaultLcmUrl) + "&recv_buf_size=4194304";
  std::string calibration_file, screenshot, select = "0:0";
  int images_needed = 1;
  double seconds = 0.0;
  ViewOptions options;
  app.add_option("--lcm-url", url, "LCM URL to listen on (the daemon's default with a larger receive buffer)")
      ->capture_default_str();
  app.add_option("--calibration", calibration_file,
                 "the daemon's stereo calibration file: needed for the chain and the epipolar curves");
  app.add_option("--zoom", options.zoom, "view pixels per debug-image pixel")->capture_default_str();
  app.add_option("--select", select, "CAMERA:BLOB whose epipolar curves are drawn (a click selects too)")
      ->capture_default_str();
  app.add_option("--screenshot", screenshot, "write the picture to this PNG and exit (after --images or --seconds)");
  app.add_option("--images", images_needed, "with --screenshot: after this many complete debug image sets")
      ->capture_default_str();
  app.add_option("--seconds", seconds, "exit after this many seconds (with --screenshot: write it then at the latest)")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "fingertrack-view: %s\n", e.what());
    return kExitBadInput;
  }
  try {
    throwIfInvalid("command line", options.validate(), "--");
    if (images_needed < 1) throw InputError("command line", "--images", std::to_string(images_needed), "must be >= 1");
    if (!(seconds >= 0.0)) throw InputError("command line", "--seconds", formatValue(seconds), "must be >= 0");
    std::optional<Rig> rig;
    if (!calibration_file.empty()) rig = loadStereoCalibration(calibration_file);
    auto subscriber = std::make_unique<Subscriber>(Subscriber{ViewerState(rig ? rig->cameraCount() : 2), false});
    Interaction interaction{subscriber.get(), options, parseSelection(select), false};

    lcm::LCM lcm(url);
    if (!lcm.good()) throw InputError("command line", "--lcm-url", url, "LCM cannot open it");
    lcm.subscribe(kDebugImageChannel, &Subscriber::onImage, subscriber.get())->setQueueCapacity(16);
    lcm.subscribe(kPoseChannel, &Subscriber::onPose, subscriber.get())->setQueueCapacity(1000);
    lcm.subscribe(kGrabChannel, &Subscriber::onGrab, subscriber.get())->setQueueCapacity(0);
    lcm.subscribe(kStatusChannel, &Subscriber::onStatus, subscriber.get())->setQueueCapacity(16);
    lcm.subscribe(kBlobsChannel, &Subscriber::onBlobs, subscriber.get())->setQueueCapacity(1000);
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);

    cv::namedWindow(kWindow, cv::WINDOW_AUTOSIZE);
    cv::setMouseCallback(kWindow, onMouse, &interaction);
    std::fprintf(stderr, "fingertrack-view: listening on %s (keys: n next blob, c next camera, q quit)\n", url.c_str());

    const auto start = std::chrono::steady_clock::now();
    auto last_draw = start - std::chrono::seconds(1);
    cv::Mat view = composeView(subscriber->state, rig ? &*rig : nullptr, interaction.selection, hostNowNs(), options);
    cv::imshow(kWindow, view);
    while (!g_stop) {
      if (lcm.handleTimeout(10) < 0) {
        if (g_stop || url.rfind("file://", 0) == 0) break;
        std::fprintf(stderr, "fingertrack-view: LCM stopped receiving on %s\n", url.c_str());
        return 1;
      }
      // Take everything that is waiting before drawing once.
      for (int i = 0; i < 1000 && lcm.handleTimeout(0) > 0; ++i) {
      }
      const ViewerState& state = subscriber->state;
      const std::optional<std::int64_t> sequence = state.completeImageSequence();
      const pose_t* pose = state.pose(sequence);
      const bool screenshot_ready = !screenshot.empty() && state.completeImageSets() >= images_needed &&
                                    pose != nullptr && sequence && pose->sequence == *sequence;
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const bool out_of_time = seconds > 0.0 && elapsed >= seconds;
      const auto now = std::chrono::steady_clock::now();
      if (screenshot_ready || out_of_time ||
          ((subscriber->changed || interaction.changed) && now - last_draw > std::chrono::milliseconds(33))) {
        view = composeView(state, rig ? &*rig : nullptr, interaction.selection, hostNowNs(), options);
        cv::imshow(kWindow, view);
        subscriber->changed = interaction.changed = false;
        last_draw = now;
      }
      const int key = cv::waitKey(1);
      if (key == 'q' || key == 27) break;
      if (key == 'n') {
        ++interaction.selection.blob;
        interaction.changed = true;
      }
      if (key == 'c' && sequence) {
        interaction.selection = {(interaction.selection.camera + 1) % static_cast<int>(state.images(*sequence).size()), 0};
        interaction.changed = true;
      }
      if (screenshot_ready || (out_of_time && !screenshot.empty())) {
        if (!cv::imwrite(screenshot, view)) {
          std::fprintf(stderr, "fingertrack-view: cannot write %s\n", screenshot.c_str());
          return 1;
        }
        std::fprintf(stderr, "fingertrack-view: wrote %s (%d image sets, frame %lld)\n", screenshot.c_str(),
                     state.completeImageSets(), sequence ? static_cast<long long>(*sequence) : -1LL);
        if (!sequence) {
          std::fprintf(stderr, "fingertrack-view: no debug images arrived (is lcm.debug_image_rate_hz > 0?)\n");
          return 1;
        }
        return 0;
      }
      if (out_of_time) break;
    }
    return 0;
  } catch (const InputError& e) {
    std::fprintf(stderr, "fingertrack-view: %s\n", e.what());
    return kExitBadInput;
  }
}
