// StereoPairer against simulated rigs whose ground truth is the frame number: every camera
// exposes frame k at k · period + its own offset, and the frames of one set must share k.
#include "fingertrack/capture/stereo_pairer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "fingertrack/core/input_error.hpp"

// Counts operator new while armed: everything the pairer, the pool and the queue might allocate
// goes through it. GCC cannot see that these replacements pair malloc with free.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
namespace {
std::atomic<bool> g_count_new{false};
std::atomic<long> g_news{0};
}  // namespace
void* operator new(std::size_t size) {
  if (g_count_new.load(std::memory_order_relaxed)) g_news.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
// The nothrow forms too (std::stable_sort asks for one), so that every new of the process pairs
// with this delete (AddressSanitizer checks that).
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  if (g_count_new.load(std::memory_order_relaxed)) g_news.fetch_add(1);
  return std::malloc(size == 0 ? 1 : size);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace fingertrack {
namespace {

struct Event {
  CameraIndex camera = 0;
  /// The truth: the exposure instant k.
  std::int64_t frame = 0;
  /// What the camera numbers it (frame, unless it slipped).
  std::int64_t sequence = 0;
  TimeNs t_ns = 0;
  std::int64_t device_t_ns = kNoDeviceTime;
  TimeNs arrival_ns = 0;
};

struct RigSim {
  int cameras = 2;
  TimeNs period_ns = 33'333'333;
  /// Per camera: constant exposure offset, and uniform jitter ± jitter_ns.
  std::vector<TimeNs> offset_ns{0, 300'000};
  TimeNs jitter_ns = 100'000;
  /// Per camera, frame numbers it never delivers.
  std::vector<std::set<std::int64_t>> missing{{}, {}};
  /// Arrival = t + 1..max_delay (so arrivals interleave across cameras).
  TimeNs max_delay_ns = 12'000'000;
  unsigned seed = 3;
  /// With a shared device clock every frame carries its exact exposure instant as device_t_ns,
  /// while t_ns (the host mapping) is off by the camera's own bias.
  bool shared_device_clock = false;
  std::vector<TimeNs> host_bias_ns{0, 0};
  /// Per camera, the frame from which its numbering runs one behind (a silently skipped
  /// frame: the counter did not advance); -1 (or no entry): never. Missing biases are 0.
  std::vector<std::int64_t> sequence_slip_at{-1, -1};

  /// All frames 0..count-1 of all cameras, in arrival order.
  std::vector<Event> events(std::int64_t count) const {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<TimeNs> jitter(-jitter_ns, jitter_ns);
    std::uniform_int_distribution<TimeNs> delay(1'000'000, max_delay_ns);
    std::vector<Event> out;
    for (std::int64_t k = 0; k < count; ++k) {
      for (int c = 0; c < cameras; ++c) {
        const TimeNs t = 1'000'000'000 + k * period_ns + offset_ns[static_cast<size_t>(c)] + jitter(rng);
        const TimeNs arrival = t + delay(rng);
        const auto i = static_cast<size_t>(c);
        if (missing[i].count(k)) continue;
        const std::int64_t slip_at = i < sequence_slip_at.size() ? sequence_slip_at[i] : -1;
        const TimeNs bias = i < host_bias_ns.size() ? host_bias_ns[i] : 0;
        const std::int64_t sequence = slip_at >= 0 && k >= slip_at ? k - 1 : k;
        const std::int64_t device_t = shared_device_clock ? 1'000'000'000 + k * period_ns : kNoDeviceTime;
        out.push_back({c, k, sequence, t + bias, device_t, arrival});
      }
    }
    // Per camera the arrival order is the exposure order (one stream), across cameras it mixes.
    std::vector<TimeNs> last(static_cast<size_t>(cameras), 0);
    for (Event& e : out) {
      e.arrival_ns = std::max(e.arrival_ns, last[static_cast<size_t>(e.camera)] + 1);
      last[static_cast<size_t>(e.camera)] = e.arrival_ns;
    }
    std::stable_sort(out.begin(), out.end(),
                     [](const Event& a, const Event& b) { return a.arrival_ns < b.arrival_ns; });
    return out;
  }
};

struct Result {
  std::int64_t sets = 0;
  std::int64_t mispaired = 0;
};

/// The truth of each frame in flight, by the pool's (fixed) frame addresses: a fixed table, so
/// that checking allocates nothing.
class TruthTable {
 public:
  void set(const CameraFrame* frame, std::int64_t k) {
    for (Entry& e : entries_) {
      if (e.frame == frame || e.frame == nullptr) {
        e = {frame, k};
        return;
      }
    }
    ADD_FAILURE() << "truth table full";
  }
  std::int64_t get(const CameraFrame* frame) const {
    for (const Entry& e : entries_)
      if (e.frame == frame) return e.k;
    return -1;
  }

 private:
  struct Entry {
    const CameraFrame* frame = nullptr;
    std::int64_t k = 0;
  };
  std::array<Entry, 64> entries_{};
};

/// Pushes the events through the pairer; every completed set is checked against the frame
/// numbers and released at once, as the tracking thread would.
Result runPairer(const std::vector<Event>& events, FramePool& pool, StereoPairer& pairer) {
  Result result;
  FrameSet set;
  static TruthTable truth;
  for (const Event& e : events) {
    CameraFrame* frame = pool.acquire();
    if (frame == nullptr) {
      ADD_FAILURE() << "pool exhausted";
      return result;
    }
    frame->camera = e.camera;
    frame->sequence = e.sequence;
    frame->t_ns = e.t_ns;
    frame->device_t_ns = e.device_t_ns;
    frame->arrival_t_ns = e.arrival_ns;
    truth.set(frame, e.frame);
    if (pairer.push(frame, set)) {
      ++result.sets;
      const std::int64_t k = truth.get(set.frames[0]);
      for (int c = 0; c < set.camera_count; ++c) {
        if (truth.get(set.frames[static_cast<size_t>(c)]) != k ||
            set.frames[static_cast<size_t>(c)]->camera != c) {
          ++result.mispaired;
        }
      }
      pool.release(set);
    }
  }
  return result;
}

TEST(StereoPairer, PairsInterleavedFramesByTimeAndCountsTheUnpairable) {
  RigSim rig;
  rig.missing = {{5, 6, 40}, {20, 77, 78, 79}};
  const auto events = rig.events(300);
  FramePool pool(32);
  StereoPairer pairer(pool);
  const Result result = runPairer(events, pool, pairer);
  pairer.flush();
  EXPECT_EQ(result.mispaired, 0);
  EXPECT_EQ(result.sets, 300 - 7);
  const PairingStatus status = pairer.status();
  EXPECT_EQ(status.sets, result.sets);
  // Each camera's frames whose partner is missing are dropped, and nothing else.
  EXPECT_EQ(status.dropped[0], 4);
  EXPECT_EQ(status.dropped[1], 3);
  EXPECT_EQ(status.frames[0], 297);
  EXPECT_EQ(status.frames[1], 296);
  EXPECT_EQ(pool.available(), pool.capacity()) << "every frame back in the pool";
  EXPECT_EQ(pool.misreleased(), 0);
}

TEST(StereoPairer, EstimatesThePeriodAndTakesAQuarterOfItCappedAt2ms) {
  for (const TimeNs period : {TimeNs{33'333'333}, TimeNs{5'000'000}}) {
    RigSim rig;
    rig.period_ns = period;
    rig.max_delay_ns = 3'000'000;
    rig.missing = {{3}, {10, 11}};  // gaps must not look like a longer period
    FramePool pool(32);
    StereoPairer pairer(pool);
    const Result result = runPairer(rig.events(100), pool, pairer);
    EXPECT_EQ(result.mispaired, 0);
    const PairingStatus status = pairer.status();
    EXPECT_NEAR(static_cast<double>(status.frame_period_ns), static_cast<double>(period),
                2.0 * static_cast<double>(rig.jitter_ns));
    EXPECT_EQ(status.tolerance_ns, std::min<TimeNs>(status.frame_period_ns / 4, 2'000'000));
  }
}

TEST(StereoPairer, ThreeCameras) {
  RigSim rig;
  rig.cameras = 3;
  rig.offset_ns = {0, -400'000, 250'000};
  rig.missing = {{}, {50}, {51, 52}};
  FramePool pool(48);
  StereoPairerOptions options;
  options.camera_count = 3;
  StereoPairer pairer(pool, options);
  const Result result = runPairer(rig.events(200), pool, pairer);
  pairer.flush();
  EXPECT_EQ(result.mispaired, 0);
  EXPECT_EQ(result.sets, 197);
  const PairingStatus status = pairer.status();
  EXPECT_EQ(status.dropped[0], 3);
  EXPECT_EQ(status.dropped[1], 2);
  EXPECT_EQ(status.dropped[2], 1);
  EXPECT_EQ(pool.available(), pool.capacity());
}

TEST(StereoPairer, SetTimeIsTheMeanAndSkewTheSpread) {
  FramePool pool(4);
  StereoPairerOptions options;
  options.frame_period_ns = 10'000'000;
  StereoPairer pairer(pool, options);
  FrameSet set;
  CameraFrame* a = pool.acquire();
  a->camera = 1;
  a->t_ns = 1'000'600;
  a->arrival_t_ns = 9'000'000;
  CameraFrame* b = pool.acquire();
  b->camera = 0;
  b->t_ns = 1'000'000;
  b->arrival_t_ns = 8'000'000;
  EXPECT_FALSE(pairer.push(a, set));
  ASSERT_TRUE(pairer.push(b, set));
  EXPECT_EQ(set.frames[0], b);
  EXPECT_EQ(set.frames[1], a);
  EXPECT_EQ(set.t_ns, 1'000'300);
  EXPECT_EQ(set.skew_ns, 600);
  EXPECT_EQ(set.arrival_t_ns, 9'000'000);
  EXPECT_EQ(set.index, 0);
  pool.release(set);
}

TEST(StereoPairer, AStalledCameraCostsOnlyTheOthersPendingLimit) {
  RigSim rig;
  for (std::int64_t k = 30; k < 130; ++k) rig.missing[1].insert(k);
  FramePool pool(16);
  StereoPairer pairer(pool);
  const Result result = runPairer(rig.events(200), pool, pairer);
  EXPECT_EQ(result.mispaired, 0);
  EXPECT_EQ(result.sets, 100);
  EXPECT_EQ(pairer.status().dropped[0], 100);
  EXPECT_LE(pool.capacity() - pool.available(), pairer.options().pending_per_camera)
      << "the pairer holds at most pending_per_camera frames of the running camera";
}

TEST(StereoPairer, TimeGoingBackDropsTheCamerasWaitingFrames) {
  FramePool pool(8);
  StereoPairerOptions options;
  options.frame_period_ns = 10'000'000;
  StereoPairer pairer(pool, options);
  FrameSet set;
  for (TimeNs t : {TimeNs{100'000'000}, TimeNs{110'000'000}, TimeNs{50'000'000}}) {
    CameraFrame* frame = pool.acquire();
    frame->camera = 0;
    frame->t_ns = t;
    EXPECT_FALSE(pairer.push(frame, set));
  }
  EXPECT_EQ(pairer.status().dropped[0], 2);
  CameraFrame* partner = pool.acquire();
  partner->camera = 1;
  partner->t_ns = 50'000'100;
  ASSERT_TRUE(pairer.push(partner, set));
  EXPECT_EQ(set.frames[0]->t_ns, 50'000'000);
  pool.release(set);
  EXPECT_EQ(pool.available(), pool.capacity());
}

// Cameras on different links map to the host clock with different latency biases; with a shared
// device clock (PTP, the virtual rig) pairing by device time is exact whatever the bias.
TEST(StereoPairer, DeviceClockPairsWhereHostMappingsDisagree) {
  RigSim rig;
  rig.period_ns = 10'000'000;
  rig.max_delay_ns = 4'000'000;
  rig.shared_device_clock = true;
  rig.host_bias_ns = {0, 3'000'000};  // beyond the 2 ms tolerance
  rig.missing = {{7}, {30, 31}};
  const auto events = rig.events(300);
  for (const PairClock clock : {PairClock::kHost, PairClock::kDevice}) {
    FramePool pool(32);
    StereoPairerOptions options;
    options.pair_clock = clock;
    StereoPairer pairer(pool, options);
    const Result result = runPairer(events, pool, pairer);
    pairer.flush();
    EXPECT_EQ(result.mispaired, 0) << toString(clock);
    if (clock == PairClock::kDevice) {
      EXPECT_EQ(result.sets, 300 - 3);
      EXPECT_NEAR(static_cast<double>(pairer.status().skew_ns[1]), 0.0, 1.0);
    } else {
      EXPECT_EQ(result.sets, 0) << "the host mappings are 3 ms apart";
    }
    EXPECT_EQ(pool.available(), pool.capacity());
  }
}

TEST(StereoPairer, DeviceClockRefusesFramesWithoutADeviceTime) {
  RigSim rig;
  const auto events = rig.events(20);  // no device clock
  FramePool pool(8);
  StereoPairerOptions options;
  options.pair_clock = PairClock::kDevice;
  StereoPairer pairer(pool, options);
  EXPECT_EQ(runPairer(events, pool, pairer).sets, 0);
  EXPECT_EQ(pairer.status().no_device_time, 40);
  EXPECT_EQ(pool.available(), pool.capacity());
}

// Camera 1 skips a frame without its counter advancing: from frame 50 on its sequence runs one
// behind while its times stay right. The first set after the slip reveals it (within one
// period of the slipped frame), is held back, and the next set confirms the new offset; every
// set that goes out pairs the same exposure.
TEST(StereoPairer, ASequenceSlipIsDetectedAtOnceAndNoSetPairsWrongly) {
  RigSim rig;
  rig.period_ns = 10'000'000;
  rig.max_delay_ns = 4'000'000;
  rig.sequence_slip_at = {-1, 50};
  FramePool pool(32);
  StereoPairer pairer(pool);
  std::vector<Event> events = rig.events(200);
  const auto slip = std::find_if(events.begin(), events.end(),
                                 [](const Event& e) { return e.camera == 1 && e.frame == 50; });
  ASSERT_NE(slip, events.end());
  const std::vector<Event> before(events.begin(), slip + 1);
  const std::vector<Event> after(slip + 1, events.end());
  Result result = runPairer(before, pool, pairer);
  // The slipped frame's own set either just went out held back, or waits for camera 0's frame,
  // which arrives within a period.
  const std::vector<Event> next_period(after.begin(), after.begin() + 2);
  const Result next = runPairer(next_period, pool, pairer);
  EXPECT_EQ(pairer.status().slips[1], 1) << "detected within one frame period";
  const Result rest = runPairer(std::vector<Event>(after.begin() + 2, after.end()), pool, pairer);
  pairer.flush();
  EXPECT_EQ(result.mispaired + next.mispaired + rest.mispaired, 0);
  const PairingStatus status = pairer.status();
  EXPECT_EQ(status.slips[1], 1);
  EXPECT_EQ(status.held_back, 1);
  EXPECT_EQ(result.sets + next.sets + rest.sets, 200 - 1);
  EXPECT_EQ(status.slips[0], 0);
  EXPECT_EQ(pool.available(), pool.capacity());
}

// A camera whose clock leaps ahead (a device clock reset forward, a mapping that jumped) or
// steps back is counted; none of its frames pair with the wrong exposure.
TEST(StereoPairer, TimeJumpsAreCountedAndNeverPairWrongly) {
  RigSim rig;
  rig.period_ns = 10'000'000;
  rig.max_delay_ns = 4'000'000;
  std::vector<Event> events = rig.events(200);
  for (Event& e : events) {
    if (e.camera == 1 && e.frame >= 80 && e.frame < 120) e.t_ns += 20 * rig.period_ns + 5'000'000;
    if (e.camera == 1 && e.frame == 150) e.t_ns -= 3 * rig.period_ns;
  }
  FramePool pool(32);
  StereoPairer pairer(pool);
  const Result result = runPairer(events, pool, pairer);
  pairer.flush();
  EXPECT_EQ(result.mispaired, 0);
  const PairingStatus status = pairer.status();
  // Forward at 80, back at 120 and at 150; frame 151 comes 4 periods after 150, which is within
  // the kMaxLeapPeriods allowance.
  EXPECT_EQ(status.time_jumps[1], 3);
  EXPECT_EQ(status.time_jumps[0], 0);
  EXPECT_GE(result.sets, 200 - 40 - 2 - 4);
  EXPECT_EQ(pool.available(), pool.capacity());
}

TEST(StereoPairer, InvalidCameraIndexIsReleasedAndCounted) {
  FramePool pool(2);
  StereoPairer pairer(pool);
  FrameSet set;
  CameraFrame* frame = pool.acquire();
  frame->camera = 2;
  EXPECT_FALSE(pairer.push(frame, set));
  EXPECT_EQ(pairer.status().invalid, 1);
  EXPECT_EQ(pool.available(), 2);
}

struct SkewCase {
  TimeNs offset_ns;
  bool desync;
  bool sets_form;
};

class StereoPairerDesync : public ::testing::TestWithParam<SkewCase> {};

TEST_P(StereoPairerDesync, PersistentSkewIsReportedWithItsSize) {
  RigSim rig;
  rig.offset_ns = {0, GetParam().offset_ns};
  FramePool pool(32);
  StereoPairer pairer(pool);
  const Result result = runPairer(rig.events(600), pool, pairer);
  EXPECT_EQ(result.mispaired, 0);
  const PairingStatus status = pairer.status();
  ASSERT_GE(status.windows, 4);
  EXPECT_EQ(status.desync, GetParam().desync);
  EXPECT_NEAR(static_cast<double>(status.skew_ns[1]), static_cast<double>(GetParam().offset_ns),
              30'000.0);
  EXPECT_EQ(status.skew_ns[0], 0);
  if (GetParam().sets_form) {
    EXPECT_GT(status.paired_fraction, 0.95);
  } else {
    EXPECT_EQ(result.sets, 0);
    EXPECT_EQ(status.paired_fraction, 0.0);
  }
}

// Tolerance 2 ms (period 33 ms): ¼ ms is in sync, 1.5 ms still pairs but is over half the
// tolerance, 6 ms and −9 ms pair nothing.
INSTANTIATE_TEST_SUITE_P(Offsets, StereoPairerDesync,
                         ::testing::Values(SkewCase{250'000, false, true},
                                           SkewCase{1'500'000, true, true},
                                           SkewCase{-1'500'000, true, true},
                                           SkewCase{6'000'000, true, false},
                                           SkewCase{-9'000'000, true, false}));

TEST(StereoPairer, NoAllocationInSteadyState) {
  RigSim rig;
  rig.missing = {{70, 71}, {90}};
  const auto events = rig.events(400);
  FramePool pool(32, 64, 48);
  StereoPairer pairer(pool);
  runPairer(std::vector<Event>(events.begin(), events.begin() + 100), pool, pairer);
  const std::vector<Event> rest(events.begin() + 100, events.end());
  g_news = 0;
  g_count_new = true;
  const Result result = runPairer(rest, pool, pairer);
  g_count_new = false;
  EXPECT_EQ(g_news.load(), 0);
  EXPECT_GT(result.sets, 250);
}

TEST(StereoPairer, ConcurrentCaptureThreadsPairCorrectlyAndLoseNothingUncounted) {
  constexpr int kFrames = 20'000;
  FramePool pool(64);
  StereoPairerOptions options;
  options.frame_period_ns = 10'000'000;
  options.pending_per_camera = 8;
  StereoPairer pairer(pool, options);
  std::atomic<long> sets{0}, mispaired{0}, exhausted{0};
  std::vector<std::thread> cameras;
  for (int c = 0; c < 2; ++c) {
    cameras.emplace_back([&, c] {
      FrameSet set;
      for (int k = 0; k < kFrames; ++k) {
        CameraFrame* frame = nullptr;
        while ((frame = pool.acquire()) == nullptr) {
          ++exhausted;
          std::this_thread::yield();
        }
        frame->camera = c;
        frame->sequence = k;
        frame->t_ns = static_cast<TimeNs>(k) * 10'000'000 + c * 100'000;
        if (pairer.push(frame, set)) {
          ++sets;
          if (set.frames[0]->sequence != set.frames[1]->sequence) ++mispaired;
          pool.release(set);
        }
      }
    });
  }
  for (auto& thread : cameras) thread.join();
  pairer.flush();
  const PairingStatus status = pairer.status();
  EXPECT_EQ(mispaired.load(), 0);
  EXPECT_EQ(status.sets, sets.load());
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(status.frames[static_cast<size_t>(c)], kFrames);
    EXPECT_EQ(status.sets + status.dropped[static_cast<size_t>(c)], kFrames) << "camera " << c;
  }
  EXPECT_EQ(pool.available(), pool.capacity());
  EXPECT_EQ(pool.misreleased(), 0);
}

TEST(StereoPairer, InvalidOptionsAreInputErrors) {
  FramePool pool(2);
  StereoPairerOptions options;
  options.camera_count = 1;
  EXPECT_THROW(StereoPairer(pool, options), InputError);
  options = {};
  options.frame_period_ns = 10'000'000;
  options.tolerance_ns = 6'000'000;
  EXPECT_THROW(StereoPairer(pool, options), InputError);
  options = {};
  options.pending_per_camera = StereoPairer::kMaxPending + 1;
  EXPECT_THROW(StereoPairer(pool, options), InputError);
}

TEST(FramePool, HandsOutEachFrameOnceAndIgnoresForeignOrDoubleReleases) {
  FramePool pool(2, 8, 4);
  CameraFrame* a = pool.acquire();
  CameraFrame* b = pool.acquire();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  EXPECT_NE(a, b);
  EXPECT_EQ(a->image.pixels.size(), 32u);
  EXPECT_EQ(pool.acquire(), nullptr);
  EXPECT_EQ(pool.exhausted(), 1);
  pool.release(a);
  pool.release(a);
  CameraFrame foreign;
  pool.release(&foreign);
  EXPECT_EQ(pool.misreleased(), 2);
  EXPECT_EQ(pool.available(), 1);
  EXPECT_EQ(pool.acquire(), a);
}

}  // namespace
}  // namespace fingertrack
