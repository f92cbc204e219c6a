#include "fingertrack/rig/virtual_rig.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <mutex>
#include <thread>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/replay_writer.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {

namespace {

/// GigE Vision bootstrap register SCPS0 (stream channel 0 packet size, low 16 bits).
constexpr guint32 kStreamPacketSizeRegister = 0x0d04;
/// How often a camera in software-trigger mode looks for a trigger (ArvFakeCamera polls).
constexpr double kTriggerPollHz = 2000.0;
constexpr std::int64_t kLegacyIdCount = 65535;
/// Nice value of the cameras' serving threads: a camera is hardware of its own, and on a busy
/// host a thread at nice 0 wakes late enough to miss frame instants.
constexpr int kServingNice = -10;
constexpr int kServingRealtimePriority = 10;
/// GigE Vision bootstrap register "Current IP address" of network interface 0.
constexpr guint32 kCurrentIpAddressRegister = 0x0024;
constexpr std::uint16_t kGvcpPort = 3956;
/// How long after a frame instant a camera that has not filled it yet gets woken: its serving
/// thread fills within tens of µs of the instant when it is awake.
constexpr std::int64_t kWakeAfterInstantMaxNs = 300'000;

/// Sets the calling thread's nice value (new threads inherit it); returns the previous one.
int setThreadNice(int value) {
  const auto tid = static_cast<id_t>(gettid());
  const int previous = getpriority(PRIO_PROCESS, tid);
  setpriority(PRIO_PROCESS, tid, value);  // refused without CAP_SYS_NICE: then it stays
  return previous;
}

std::int64_t wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

RigTrigger parseRigTrigger(const std::string& text, const std::string& file, const std::string& key) {
  if (text == "free" || text == "free_run") return RigTrigger::kFreeRun;
  if (text == "software") return RigTrigger::kSoftware;
  throw InputError(file, key, text, "must be free or software");
}

std::int64_t VirtualRigOptions::periodUs() const {
  return fps_hz > 0.0 ? std::llround(1e6 / fps_hz) : 0;
}

Violations VirtualRigOptions::validate() const {
  Checks checks;
  checks.require(!scenario.empty(), "scenario", scenario, "must name a scenario");
  // The fake camera's sensor is 2048 × 2048.
  checks.inRange("width_px", width_px, 16, 2048);
  checks.inRange("height_px", height_px, 16, 2048);
  checks.inRange("fps_hz", fps_hz, 1.0, 1000.0);
  checks.inRange("packet_loss", packet_loss, 0.0, 0.5);
  checks.require(interfaces.size() == 2, "interfaces", std::to_string(interfaces.size()),
                 "the rig has two cameras: name two interfaces");
  checks.require(serials.size() == interfaces.size(), "serials", std::to_string(serials.size()),
                 "one serial number per interface");
  for (const std::string& serial : serials)
    checks.require(!serial.empty() && serial.size() < 16, "serials", serial,
                   "1 to 15 characters (GigE Vision serial number field)");
  if (serials.size() == 2)
    checks.require(serials[0] != serials[1], "serials", serials[1], "must differ from each other");
  // Above 16 KiB the fake camera's 64 KiB packet buffer still fits, but no NIC does.
  checks.inRange("packet_size_bytes", packet_size_bytes, 576, 16384);
  checks.inRange("ring_frames", ring_frames, 2, 7200);
  checks.inRange("record_served", static_cast<double>(record_served), 0.0, 1e9);
  return checks.take();
}

struct VirtualRig::Impl {
  /// One frame set of the ring: rendered by the render thread, read by the cameras.
  struct Slot {
    std::mutex mutex;
    std::int64_t index = -1;
    std::vector<Image> images;
  };
  /// What a camera's fill callback needs; its address is the callback's user data.
  struct Feed {
    Impl* impl = nullptr;
    CameraIndex camera = 0;
    std::atomic<std::int64_t> last_index{-1};
    std::atomic<std::int64_t> frames{0}, missed_instants{0}, render_waits{0}, late_renders{0},
        size_mismatches{0}, wakeups{0};
    /// The camera's GVCP address, for the waker's datagrams.
    sockaddr_in gvcp_address{};
    ArvFakeCamera* fake = nullptr;
    /// served[k]: frame k was filled (the first options.record_served frames).
    std::vector<std::uint8_t> served;
    // Touched by this camera's serving thread only.
    std::vector<Image> late_images;
    std::unique_ptr<sim::Simulator> late_simulator;
    std::unique_ptr<sim::FrameTruth> late_truth;
  };

  VirtualRigOptions options;
  std::int64_t period_ns = 0;
  std::unique_ptr<sim::Simulator> renderer;  // the render thread's
  std::unique_ptr<sim::Simulator> truths;    // truth only (const use from any thread)
  sim::ScenarioSpec spec;
  Rig rig;

  std::vector<Slot> ring;
  std::array<Feed, 2> feeds;
  std::vector<ArvGvFakeCamera*> cameras;

  std::mutex render_mutex;
  std::condition_variable rendered;  // a slot got a new set
  std::condition_variable served;    // a camera took a set (the ring may move on)
  std::int64_t last_rendered = -1;
  bool render_stop = false;
  std::thread render_thread;

  /// Wall time (ns) of served frame 0; 0 until the first fill.
  std::atomic<std::int64_t> epoch_ns{0};
  // The waker (free run): see wakeLoop.
  std::mutex wake_mutex;
  std::condition_variable wake_stop_signal;
  bool wake_stop = false;
  int wake_socket = -1;
  std::thread wake_thread;
  // Software trigger: frames are numbered by trigger, shared by the cameras.
  std::mutex trigger_mutex;
  std::int64_t trigger_index = -1;
  std::int64_t trigger_wall_ns = 0;

  std::int64_t indexFor(CameraIndex camera, std::int64_t now_ns);
  void fill(Feed& feed, ArvBuffer* buffer) noexcept;
  const std::vector<Image>* waitForSet(Feed& feed, std::int64_t index, std::unique_lock<std::mutex>& slot_lock);
  void renderLoop();
  void wakeLoop();
  void startWaking();
  void stopWaking() noexcept;
  std::int64_t renderBase();
  void renderInto(std::int64_t index, std::vector<Image>& images, sim::FrameTruth& truth);
};

void VirtualRig::Impl::renderInto(std::int64_t index, std::vector<Image>& images,
                                  sim::FrameTruth& truth) {
  renderer->render(static_cast<int>(index % renderer->frameCount()), images, truth);
}

/// The lowest frame a camera may still ask for: the ring holds [base, base + ring).
std::int64_t VirtualRig::Impl::renderBase() {
  std::int64_t base = -1;
  for (const Feed& feed : feeds) {
    const std::int64_t next = feed.last_index.load() + 1;
    base = base < 0 ? next : std::min(base, next);
  }
  // In free run the frame due now is ahead of both cameras when they fell behind.
  const std::int64_t epoch = epoch_ns.load();
  if (epoch != 0 && options.trigger == RigTrigger::kFreeRun)
    base = std::max(base, (wallNowNs() - epoch) / period_ns);
  return std::max<std::int64_t>(base, 0);
}

void VirtualRig::Impl::renderLoop() {
  std::vector<Image> images;
  sim::FrameTruth truth;
  const auto ring_size = static_cast<std::int64_t>(ring.size());
  std::unique_lock lock(render_mutex);
  while (!render_stop) {
    const std::int64_t base = renderBase();
    const std::int64_t next = std::max(last_rendered + 1, base);
    if (next >= base + ring_size) {
      // A frame period at most: in free run the base moves with the clock.
      served.wait_for(lock, std::chrono::nanoseconds(period_ns));
      continue;
    }
    lock.unlock();
    renderInto(next, images, truth);
    Slot& slot = ring[static_cast<std::size_t>(next % ring_size)];
    {
      std::lock_guard slot_lock(slot.mutex);
      std::swap(slot.images, images);
      slot.index = next;
    }
    lock.lock();
    last_rendered = next;
    rendered.notify_all();
  }
}

// Aravis 0.8's fake GigE camera sleeps in g_poll until its next frame instant, and computes
// the timeout as (next_timestamp_us - g_get_real_time ()) in unsigned arithmetic: when the
// instant passes between its loop test and that subtraction (it spins with timeout 0 through
// the last millisecond), the timeout wraps and is clamped to 100 ms, and the camera sleeps
// through ten frame instants unless a GVCP packet arrives. Measured before this: 10-18 % of
// the instants missed, in gaps of 20 and 110 ms. Any datagram on the GVCP socket ends the
// poll, and the camera then fills the frame it is late for at once; an empty one is read as
// 0 bytes and ignored by the camera. So shortly after each instant the waker sends one to every
// camera that has not filled the instant yet.
void VirtualRig::Impl::wakeLoop() {
  const std::int64_t wake_after_ns = std::min(kWakeAfterInstantMaxNs, period_ns / 8);
  std::int64_t instant = -1;
  std::unique_lock lock(wake_mutex);
  while (!wake_stop) {
    const std::int64_t epoch = epoch_ns.load();
    if (epoch == 0) {
      wake_stop_signal.wait_for(lock, std::chrono::nanoseconds(period_ns));
      continue;
    }
    const std::int64_t due = std::max((wallNowNs() - epoch) / period_ns, instant);
    lock.unlock();
    for (Feed& feed : feeds) {
      if (feed.fake == nullptr || instant < 0 || feed.last_index.load() >= instant) continue;
      ::sendto(wake_socket, nullptr, 0, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&feed.gvcp_address),
               sizeof feed.gvcp_address);
      ++feed.wakeups;
    }
    // Sleep to the next instant's wake time on the cameras' own clock (CLOCK_REALTIME).
    instant = due + 1;
    const std::int64_t wake_ns = epoch + instant * period_ns + wake_after_ns;
    const timespec at{static_cast<time_t>(wake_ns / 1'000'000'000), static_cast<long>(wake_ns % 1'000'000'000)};
    clock_nanosleep(CLOCK_REALTIME, TIMER_ABSTIME, &at, nullptr);
    lock.lock();
  }
}

void VirtualRig::Impl::startWaking() {
  if (options.trigger != RigTrigger::kFreeRun || wake_thread.joinable()) return;
  wake_socket = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (wake_socket < 0) return;  // the cameras then keep their own timing
  {
    std::lock_guard lock(wake_mutex);
    wake_stop = false;
  }
  wake_thread = std::thread([this] { wakeLoop(); });
}

void VirtualRig::Impl::stopWaking() noexcept {
  {
    std::lock_guard lock(wake_mutex);
    wake_stop = true;
    wake_stop_signal.notify_all();
  }
  if (wake_thread.joinable()) wake_thread.join();
  if (wake_socket >= 0) ::close(wake_socket);
  wake_socket = -1;
}

std::int64_t VirtualRig::Impl::indexFor(CameraIndex camera, std::int64_t now_ns) {
  std::int64_t epoch = epoch_ns.load();
  if (epoch == 0) {
    // The first frame of either camera starts the sim clock on the frame instant it serves.
    std::int64_t first = options.trigger == RigTrigger::kFreeRun ? now_ns / period_ns * period_ns : now_ns;
    if (!epoch_ns.compare_exchange_strong(epoch, first)) first = epoch;
    epoch = first;
  }
  if (options.trigger == RigTrigger::kFreeRun) return std::max<std::int64_t>((now_ns - epoch) / period_ns, 0);
  // One trigger fires every camera within a fraction of a period: a camera that has not shown
  // the current frame yet shows it, otherwise the trigger is a new frame. A trigger a camera
  // missed (two fired before it looked) thus never shifts it against the other.
  std::lock_guard lock(trigger_mutex);
  const Feed& feed = feeds[static_cast<std::size_t>(camera)];
  if (trigger_index >= 0 && now_ns - trigger_wall_ns < period_ns / 2 && feed.last_index.load() < trigger_index)
    return trigger_index;
  ++trigger_index;
  trigger_wall_ns = now_ns;
  return trigger_index;
}

const std::vector<Image>* VirtualRig::Impl::waitForSet(Feed& feed, std::int64_t index,
                                                       std::unique_lock<std::mutex>& slot_lock) {
  Slot& slot = ring[static_cast<std::size_t>(index % static_cast<std::int64_t>(ring.size()))];
  slot_lock = std::unique_lock(slot.mutex);
  if (slot.index == index) return &slot.images;
  slot_lock.unlock();
  {
    std::unique_lock lock(render_mutex);
    served.notify_all();  // the render thread may be waiting for room
    const bool coming = last_rendered < index &&
                        index < renderBase() + static_cast<std::int64_t>(ring.size());
    if (coming) {
      ++feed.render_waits;
      rendered.wait_for(lock, std::chrono::seconds(1), [&] { return last_rendered >= index || render_stop; });
    }
  }
  slot_lock.lock();
  if (slot.index == index) return &slot.images;
  slot_lock.unlock();
  return nullptr;
}

void VirtualRig::Impl::fill(Feed& feed, ArvBuffer* buffer) noexcept {
  const std::int64_t now_ns = wallNowNs();
  const std::int64_t index = indexFor(feed.camera, now_ns);
  arv_buffer_set_frame_id(buffer, VirtualRig::frameIdOf(index));
  arv_buffer_set_timestamp(buffer, static_cast<guint64>(epoch_ns.load() + index * period_ns));
  arv_buffer_set_system_timestamp(buffer, static_cast<guint64>(now_ns));

  // The fake camera hands its own buffer to fill: writing it is what the callback is for. It
  // calls back only when the buffer holds its payload (Width × Height × pixel size); the size
  // the buffer reports counts received bytes, 0 here.
  auto* data = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_image_data(buffer, nullptr)));
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  const std::size_t bytes = static_cast<std::size_t>(options.width_px) * static_cast<std::size_t>(options.height_px);
  const bool right_size = width == options.width_px && height == options.height_px &&
                          arv_buffer_get_image_pixel_format(buffer) == ARV_PIXEL_FORMAT_MONO_8 &&
                          data != nullptr;
  if (!right_size) {
    // Whatever the client set, the buffer holds at least its own Width × Height bytes.
    ++feed.size_mismatches;
    if (data != nullptr && width > 0 && height > 0)
      std::memset(data, 0, static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  } else {
    std::unique_lock<std::mutex> slot_lock;
    const std::vector<Image>* set = waitForSet(feed, index, slot_lock);
    if (set == nullptr) {
      // Left the ring (this camera was far behind): render it here, slow but right.
      ++feed.late_renders;
      if (!feed.late_simulator)
        feed.late_simulator = std::make_unique<sim::Simulator>(rig, GloveModel{}, spec);
      if (!feed.late_truth) feed.late_truth = std::make_unique<sim::FrameTruth>();
      feed.late_simulator->render(static_cast<int>(index % feed.late_simulator->frameCount()),
                                  feed.late_images, *feed.late_truth);
      set = &feed.late_images;
    }
    std::memcpy(data, (*set)[static_cast<std::size_t>(feed.camera)].pixels.data(), bytes);
  }
  if (index < static_cast<std::int64_t>(feed.served.size())) feed.served[static_cast<std::size_t>(index)] = 1;
  const std::int64_t previous = feed.last_index.load();
  if (previous >= 0 && index > previous + 1) feed.missed_instants += index - previous - 1;
  feed.last_index.store(std::max(previous, index));
  ++feed.frames;
  std::lock_guard lock(render_mutex);
  served.notify_all();
}

namespace {

void fillFromRig(ArvBuffer* buffer, void* feed, guint32, guint32, ArvPixelFormat) {
  auto* f = static_cast<VirtualRig::Impl::Feed*>(feed);
  f->impl->fill(*f, buffer);
}

}  // namespace

VirtualRig::VirtualRig(VirtualRigOptions options) : impl_(std::make_unique<Impl>()) {
  throwIfInvalid("virtual rig", options.validate());
  Impl& m = *impl_;
  m.options = std::move(options);
  m.period_ns = m.options.periodUs() * 1000;
  m.spec = sim::scenarioByName(m.options.scenario);
  // The scenario runs at the period the cameras really have (whole µs).
  m.spec.fps = 1e9 / static_cast<double>(m.period_ns);
  if (m.options.seed != 0) m.spec.seed = m.options.seed;
  sim::SimRigOptions rig_options;
  rig_options.width_px = m.options.width_px;
  rig_options.height_px = m.options.height_px;
  m.rig = sim::makeRig(rig_options);
  m.renderer = std::make_unique<sim::Simulator>(m.rig, GloveModel{}, m.spec);
  m.truths = std::make_unique<sim::Simulator>(m.rig, GloveModel{}, m.spec);
  m.ring = std::vector<Impl::Slot>(static_cast<std::size_t>(m.options.ring_frames));
  for (std::size_t c = 0; c < m.feeds.size(); ++c) {
    m.feeds[c].impl = &m;
    m.feeds[c].camera = static_cast<CameraIndex>(c);
    m.feeds[c].served.assign(static_cast<std::size_t>(m.options.record_served), 0);
  }
}

VirtualRig::~VirtualRig() { stop(); }

void VirtualRig::attach(ArvFakeCamera* camera, CameraIndex index) {
  Impl& m = *impl_;
  Impl::Feed& feed = m.feeds.at(static_cast<std::size_t>(index));
  feed.fake = camera;
  const auto write = [&](guint32 address, std::int64_t value) {
    arv_fake_camera_write_register(camera, address, static_cast<guint32>(value));
  };
  write(ARV_FAKE_CAMERA_REGISTER_WIDTH, m.options.width_px);
  write(ARV_FAKE_CAMERA_REGISTER_HEIGHT, m.options.height_px);
  write(ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT, ARV_PIXEL_FORMAT_MONO_8);
  write(ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US, m.options.periodUs());
  // The client's mid-exposure time is the timestamp less half the exposure it reads here.
  write(ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US, std::llround(m.spec.exposure_s * 1e6));
  write(kStreamPacketSizeRegister, m.options.packet_size_bytes);
  arv_fake_camera_set_trigger_frequency(camera, kTriggerPollHz);
  guint32 address = 0;
  arv_fake_camera_read_register(camera, kCurrentIpAddressRegister, &address);
  feed.gvcp_address.sin_family = AF_INET;
  feed.gvcp_address.sin_port = htons(kGvcpPort);
  feed.gvcp_address.sin_addr.s_addr = htonl(address);
  arv_fake_camera_set_fill_pattern(camera, fillFromRig, &feed);
}

void VirtualRig::startRendering() {
  Impl& m = *impl_;
  if (m.render_thread.joinable()) return;
  {
    std::lock_guard lock(m.render_mutex);
    m.render_stop = false;
  }
  // The first ring before any camera answers: the first frames cost no wait.
  std::vector<Image> images;
  sim::FrameTruth truth;
  for (std::size_t i = 0; i < m.ring.size(); ++i) {
    if (m.ring[i].index == static_cast<std::int64_t>(i)) continue;
    m.renderInto(static_cast<std::int64_t>(i), m.ring[i].images, truth);
    m.ring[i].index = static_cast<std::int64_t>(i);
  }
  m.last_rendered = std::max<std::int64_t>(m.last_rendered, static_cast<std::int64_t>(m.ring.size()) - 1);
  m.render_thread = std::thread([&m] { m.renderLoop(); });
}

void VirtualRig::start() {
  stop();
  startRendering();
  Impl& m = *impl_;
  for (std::size_t c = 0; c < m.options.interfaces.size(); ++c) {
    // The camera's thread starts in its constructor and inherits this thread's nice value and
    // scheduling policy.
    const int nice = setThreadNice(kServingNice);
    int policy = SCHED_OTHER;
    sched_param param{};
    pthread_getschedparam(pthread_self(), &policy, &param);
    if (m.options.realtime_serving) {
      sched_param realtime{};
      realtime.sched_priority = kServingRealtimePriority;
      if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &realtime) != 0)
        throw InputError("virtual rig", "realtime_serving", "true", "SCHED_FIFO is not permitted (root needed)");
    }
    ArvGvFakeCamera* camera = arv_gv_fake_camera_new_full(m.options.interfaces[c].c_str(),
                                                          m.options.serials[c].c_str(), nullptr);
    pthread_setschedparam(pthread_self(), policy, &param);
    setThreadNice(nice);
    if (camera == nullptr || !arv_gv_fake_camera_is_running(camera)) {
      if (camera != nullptr) g_object_unref(camera);
      stop();
      throw InputError("fingertrack-sim serve", "--interfaces", m.options.interfaces[c],
                       "cannot serve a GigE Vision camera there (no such address or interface, or "
                       "its GVCP port 3956 is taken)");
    }
    m.cameras.push_back(camera);
    attach(arv_gv_fake_camera_get_fake_camera(camera), static_cast<CameraIndex>(c));
    g_object_set(camera, "gvsp-lost-ratio", m.options.packet_loss, nullptr);
  }
  // At the cameras' priority, as the cameras' own threads: it stands in for their timers.
  const int nice = setThreadNice(kServingNice);
  m.startWaking();
  setThreadNice(nice);
}

void VirtualRig::stop() noexcept {
  Impl& m = *impl_;
  m.stopWaking();
  // Joins each camera's thread, so no fill runs after this.
  for (ArvGvFakeCamera* camera : m.cameras) g_object_unref(camera);
  m.cameras.clear();
  for (Impl::Feed& feed : m.feeds) feed.fake = nullptr;
  {
    std::lock_guard lock(m.render_mutex);
    m.render_stop = true;
    m.served.notify_all();
    m.rendered.notify_all();
  }
  if (m.render_thread.joinable()) m.render_thread.join();
}

const VirtualRigOptions& VirtualRig::options() const { return impl_->options; }
const Rig& VirtualRig::rig() const { return impl_->rig; }
const GloveModel& VirtualRig::glove() const { return impl_->truths->glove(); }
const sim::Simulator& VirtualRig::simulator() const { return *impl_->truths; }
std::int64_t VirtualRig::periodNs() const { return impl_->period_ns; }

std::uint64_t VirtualRig::frameIdOf(std::int64_t index) {
  return static_cast<std::uint64_t>(index % kLegacyIdCount) + 1;
}

std::int64_t VirtualRig::deviceTimeNs(std::int64_t index) const {
  const std::int64_t epoch = impl_->epoch_ns.load();
  return epoch == 0 ? 0 : epoch + index * impl_->period_ns;
}

std::int64_t VirtualRig::lastIndexServed() const {
  std::int64_t last = -1;
  for (const Impl::Feed& feed : impl_->feeds) last = std::max(last, feed.last_index.load());
  return last;
}

VirtualCameraStats VirtualRig::stats(CameraIndex camera) const {
  const Impl::Feed& feed = impl_->feeds.at(static_cast<std::size_t>(camera));
  VirtualCameraStats s;
  s.frames = feed.frames;
  s.missed_instants = feed.missed_instants;
  s.render_waits = feed.render_waits;
  s.late_renders = feed.late_renders;
  s.size_mismatches = feed.size_mismatches;
  s.wakeups = feed.wakeups;
  guint32 packet_size = 0;
  if (feed.fake != nullptr) arv_fake_camera_read_register(feed.fake, kStreamPacketSizeRegister, &packet_size);
  s.packet_size_bytes = static_cast<int>(packet_size & 0xffff);
  return s;
}

bool VirtualRig::served(CameraIndex camera, std::int64_t index) const {
  const std::vector<std::uint8_t>& served = impl_->feeds.at(static_cast<std::size_t>(camera)).served;
  return index >= 0 && index < static_cast<std::int64_t>(served.size()) &&
         served[static_cast<std::size_t>(index)] != 0;
}

void VirtualRig::writeTruth(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw InputError(path, "", "", "cannot be opened for writing");
  const sim::Simulator& truths = *impl_->truths;
  out << sim::truthCsvHeader(truths.rig().cameraCount()) << '\n';
  const std::int64_t last = lastIndexServed();
  for (std::int64_t k = 0; k <= last; ++k) {
    sim::FrameTruth truth = truths.truth(static_cast<int>(k % truths.frameCount()));
    truth.index = static_cast<int>(k);
    truth.t_ns = deviceTimeNs(k);
    out << sim::truthCsvLine(truth) << '\n';
  }
  if (!out) throw InputError(path, "", "", "cannot be written");
}

VirtualRigDaemonSettings VirtualRig::daemonSettings() const {
  VirtualRigDaemonSettings s;
  s.packet_size_bytes = impl_->options.packet_size_bytes;
  s.software_trigger = impl_->options.trigger == RigTrigger::kSoftware;
  if (s.software_trigger) s.software_trigger_hz = 1e9 / static_cast<double>(impl_->period_ns);
  s.pair_tolerance_ms = 0.25e-6 * static_cast<double>(impl_->period_ns);
  return s;
}

void VirtualRig::writeDaemonConfig(const std::string& path) const {
  const VirtualRigDaemonSettings s = daemonSettings();
  std::ofstream out(path);
  out << "%YAML:1.0\n---\nsource:\n  aravis:\n    packet_size_bytes: " << s.packet_size_bytes
      << "\n    buffer_count: " << s.buffer_count << "\n";
  if (s.software_trigger) out << "    trigger: \"software\"\n    software_trigger_hz: " << s.software_trigger_hz << "\n";
  out << "pipeline:\n  pair_tolerance_ms: " << s.pair_tolerance_ms << "\n  pair_clock: " << s.pair_clock << "\n";
  if (!out) throw InputError(path, "", "", "cannot be written");
}

void VirtualRig::writeCalibration(const std::string& calibration_path,
                                  const std::string& glove_path) const {
  saveStereoCalibration(calibration_path, rig());
  saveGlove(glove_path, glove());
}

}  // namespace fingertrack
