// The Aravis backend against Aravis's GigE Vision simulator (arv-fake-gv-camera-0.8) over real
// UDP on loopback. The whole test process moves into a network namespace of its own before
// main() (and before Aravis starts any thread), so the simulator and every packet — discovery
// broadcasts included — stay inside it. The simulator is started and stopped by PID.
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "flyvo/hal/aravis_camera.h"
#include "flyvo/hal/common/clock.h"
#include "gv_simulator.h"

namespace flyvo::hal {
namespace {

using testsupport::kSimulator;
using testsupport::Simulator;
constexpr const char* kAddress = testsupport::kSimulatorAddress;

// Set before main() (and before Aravis starts any thread): empty when the process is in its
// own namespace with loopback up.
const std::string g_namespace_error = testsupport::enterPrivateNetwork();
const bool g_in_namespace = g_namespace_error.empty();

class HalAravisGv : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!g_in_namespace) GTEST_SKIP() << "no private network namespace: " << g_namespace_error;
    ASSERT_TRUE(sim_.start()) << "cannot start " << kSimulator << " (package aravis-tools, see scripts/setup.sh)";
  }
  static AravisOptions byIp() {
    AravisOptions o;
    o.device = kAddress;
    o.stream_thread_priority = 20;  // as onboard: the camera thread is real time
    return o;
  }
  static StreamConfig vga70() {
    StreamConfig s;
    s.width = 752;
    s.height = 480;
    s.format = PixelFormat::kGray8;
    s.fps = 70.0;
    s.buffer_count = 16;
    // The simulator's ramp scales with exposure: a short one gives black frames.
    s.exposure_us = 8000.0;
    return s;
  }
  // The simulator takes a moment to answer discovery after a (re)start.
  static ConfigResult configureWithRetry(AravisCamera& cam, StreamConfig& s) {
    ConfigResult r;
    for (int i = 0; i < 10; ++i) {
      StreamConfig attempt = s;
      r = cam.configure(attempt);
      if (r.status != ConfigStatus::kInvalid) {
        s = attempt;
        return r;
      }
      sleepForNs(300'000'000);
    }
    return r;
  }
  Simulator sim_;
};

std::int64_t percentile(std::vector<std::int64_t> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

TEST_F(HalAravisGv, ThreeHundredFramesAt70HzWithoutDrops) {
#if defined(__SANITIZE_THREAD__)
  // ThreadSanitizer slows the consumer 5-15x: a real-time no-drop check means nothing there
  // (the ASan/UBSan build still runs it).
  GTEST_SKIP() << "70 Hz real-time acceptance is not meaningful under ThreadSanitizer";
#endif
  AravisCamera cam(byIp());
  StreamConfig s = vga70();
  const ConfigResult r = configureWithRetry(cam, s);
  ASSERT_NE(r.status, ConfigStatus::kInvalid) << r.message;
  ASSERT_TRUE(cam.start().isOk()) << cam.lastError().toString();

  // The consumer is the tracker's camera thread: real time too, when allowed.
  sched_param rt{};
  rt.sched_priority = 10;
  const bool consumer_rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &rt) == 0;
  struct RestorePolicy {
    ~RestorePolicy() {
      sched_param normal{};
      pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
    }
  } restore;

  constexpr int kFrames = 300;
  std::vector<std::int64_t> latency_ns, t_ns;
  latency_ns.reserve(kFrames);
  t_ns.reserve(kFrames);
  std::uint64_t dropped = 0, non_consecutive = 0, prev = 0;
  double mean_sum = 0.0;
  for (int i = 0; i < kFrames; ++i) {
    FrameView f;
    const DequeueResult d = cam.dequeue(1'000'000'000, &f);
    ASSERT_EQ(d, DequeueResult::kFrame) << "frame " << i << ": " << cam.lastError().toString();
    dropped += f.meta.dropped_before;
    if (i > 0 && f.meta.sequence != prev + 1) ++non_consecutive;
    prev = f.meta.sequence;
    latency_ns.push_back(f.meta.t_received_ns - f.meta.t_ns);
    t_ns.push_back(f.meta.t_ns);
    if (i % 50 == 0) {
      long sum = 0;
      for (int y = 0; y < f.gray8.height; y += 8)
        for (int x = 0; x < f.gray8.width; x += 8) sum += f.gray8.at(x, y);
      mean_sum += static_cast<double>(sum) / ((f.gray8.height / 8) * (f.gray8.width / 8));
    }
    cam.requeue(f);
  }
  const AravisStats& st = cam.stats();
  const double seconds = static_cast<double>(t_ns.back() - t_ns.front()) * 1e-9;
  const double rate = static_cast<double>(kFrames - 1) / seconds;
  std::printf("[gv-sim] %d frames %dx%d Mono8 requested %.1f Hz granted %.3f Hz: delivered %.2f Hz, "
              "dequeue latency p50 %.3f ms p99 %.3f ms max %.3f ms; dropped %llu incomplete %llu "
              "aravis failures %llu underruns %llu; mean grey %.1f; SCHED_FIFO simulator %d stream thread %d "
              "consumer %d\n",
              kFrames, s.width, s.height, 70.0, s.fps, rate, static_cast<double>(percentile(latency_ns, 0.5)) * 1e-6,
              static_cast<double>(percentile(latency_ns, 0.99)) * 1e-6,
              static_cast<double>(percentile(latency_ns, 1.0)) * 1e-6, static_cast<unsigned long long>(dropped),
              static_cast<unsigned long long>(st.incomplete), static_cast<unsigned long long>(st.stream_failures),
              static_cast<unsigned long long>(st.stream_underruns), mean_sum / 6.0, sim_.realtime(),
              cam.streamThreadRealtime(), consumer_rt);
  EXPECT_EQ(dropped, 0u);
  EXPECT_EQ(non_consecutive, 0u);
  EXPECT_EQ(st.incomplete, 0u);
  EXPECT_EQ(st.stream_failures, 0u);
  EXPECT_EQ(st.stream_underruns, 0u);
  EXPECT_GT(mean_sum / 6.0, 5.0) << "frames are black: exposure too short for the simulator's ramp";
}

TEST_F(HalAravisGv, OpensByDeviceIdAndReleasesControlForTheNextClient) {
  // The listing sees the simulator, and its id opens it.
  auto devices = AravisCamera::listDevices();
  ASSERT_TRUE(devices.isOk());
  std::string id;
  for (int i = 0; i < 10 && id.empty(); ++i) {
    devices = AravisCamera::listDevices();
    for (const auto& d : *devices) {
      if (d.address == kAddress) id = d.id;
    }
    if (id.empty()) sleepForNs(200'000'000);
  }
  ASSERT_FALSE(id.empty()) << "the simulator did not show up in discovery";
  std::string device_id;
  for (int round = 0; round < 2; ++round) {
    AravisOptions o;
    o.device = round == 0 ? id : kAddress;
    AravisCamera cam(o);
    StreamConfig s = vga70();
    const ConfigResult r = configureWithRetry(cam, s);
    ASSERT_NE(r.status, ConfigStatus::kInvalid) << "round " << round << ": " << r.message;
    EXPECT_FALSE(cam.deviceId().empty());
    if (round == 0) device_id = cam.deviceId();
    EXPECT_EQ(cam.deviceId(), device_id) << "the id and the IP reach different cameras";
    ASSERT_TRUE(cam.start().isOk()) << cam.lastError().toString();
    for (int i = 0; i < 5; ++i) {
      FrameView f;
      ASSERT_EQ(cam.dequeue(1'000'000'000, &f), DequeueResult::kFrame) << "round " << round << " frame " << i;
      cam.requeue(f);
    }
  }  // the first camera's destructor must give up control, or round 1 cannot take it
}

// Aravis's in-process fake ignores the trigger; the simulator honours it.
TEST_F(HalAravisGv, SoftwareTriggerDeliversOneFramePerTrigger) {
  AravisOptions o = byIp();
  o.trigger = TriggerMode::kSoftware;
  AravisCamera cam(o);
  StreamConfig s = vga70();
  ASSERT_NE(configureWithRetry(cam, s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk()) << cam.lastError().toString();
  FrameView f;
  EXPECT_EQ(cam.dequeue(500'000'000, &f), DequeueResult::kTimeout);
  for (int i = 0; i < 3; ++i) {
    // A triggered frame can arrive incomplete on a loaded machine; Aravis then drops it and
    // counts it. Only such a counted loss earns the trigger a second try.
    DequeueResult d = DequeueResult::kTimeout;
    for (int attempt = 0; attempt < 3 && d != DequeueResult::kFrame; ++attempt) {
      const std::uint64_t lost_before = cam.stats().incomplete + cam.stats().stream_failures;
      ASSERT_TRUE(cam.softwareTrigger().isOk());
      d = cam.dequeue(3'000'000'000, &f);
      const std::uint64_t lost = cam.stats().incomplete + cam.stats().stream_failures - lost_before;
      if (d != DequeueResult::kFrame) {
        ASSERT_GT(lost, 0u) << "trigger " << i << " gave no frame and none was lost: " << cam.lastError().toString();
      }
    }
    ASSERT_EQ(d, DequeueResult::kFrame) << "trigger " << i;
    cam.requeue(f);
    EXPECT_EQ(cam.dequeue(300'000'000, &f), DequeueResult::kTimeout) << "a frame without a trigger";
  }
}

TEST_F(HalAravisGv, UnknownCameraIsNotFoundAndNamed) {
  AravisOptions o;
  o.device = "no-such-camera-flyvo";
  AravisCamera cam(o);
  StreamConfig s = vga70();
  const ConfigResult r = cam.configure(s);
  ASSERT_EQ(r.status, ConfigStatus::kInvalid);
  EXPECT_NE(r.message.find("no-such-camera-flyvo"), std::string::npos) << r.message;
}

TEST_F(HalAravisGv, KilledSimulatorGivesAClearErrorThenReconnects) {
  AravisCamera cam(byIp());
  StreamConfig s = vga70();
  ASSERT_NE(configureWithRetry(cam, s).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(cam.start().isOk());
  for (int i = 0; i < 20; ++i) {
    FrameView f;
    ASSERT_EQ(cam.dequeue(1'000'000'000, &f), DequeueResult::kFrame);
    cam.requeue(f);
  }
  sim_.stop(SIGKILL);
  const std::int64_t killed_ns = monotonicNowNs();
  DequeueResult d = DequeueResult::kFrame;
  int calls = 0;
  // Each call is bounded by its timeout, so a hang shows as a failure here, not a stuck test.
  for (; calls < 100 && d != DequeueResult::kDisconnected; ++calls) {
    FrameView f;
    d = cam.dequeue(200'000'000, &f);
    if (d == DequeueResult::kFrame) cam.requeue(f);  // frames already in flight
  }
  const double detect_s = static_cast<double>(monotonicNowNs() - killed_ns) * 1e-9;
  ASSERT_EQ(d, DequeueResult::kDisconnected) << "no disconnect reported " << detect_s << " s after the kill";
  const Status err = cam.lastError();
  EXPECT_EQ(err.code(), Errc::kDisconnected);
  EXPECT_NE(err.message().find("disconnected"), std::string::npos) << err.message();
  EXPECT_NE(err.message().find(kAddress), std::string::npos) << err.message();
  std::printf("[gv-sim] kill detected after %.2f s: %s\n", detect_s, err.toString().c_str());

  // While it is gone, calls keep returning within their timeout (reopen attempts run on the
  // backend's worker thread).
  FrameView f;
  std::int64_t slowest_ns = 0;
  for (int i = 0; i < 10; ++i) {
    const std::int64_t t0 = monotonicNowNs();
    EXPECT_EQ(cam.dequeue(200'000'000, &f), DequeueResult::kDisconnected);
    slowest_ns = std::max(slowest_ns, monotonicNowNs() - t0);
  }
  std::printf("[gv-sim] slowest dequeue(200 ms) while disconnected: %.1f ms\n", static_cast<double>(slowest_ns) * 1e-6);
  EXPECT_LT(slowest_ns, 1'000'000'000) << "dequeue() blocked far beyond its timeout while reconnecting";

  const std::int64_t restarted_ns = monotonicNowNs();
  ASSERT_TRUE(sim_.start());
  d = DequeueResult::kDisconnected;
  for (int i = 0; i < 150 && d != DequeueResult::kFrame; ++i) d = cam.dequeue(200'000'000, &f);
  ASSERT_EQ(d, DequeueResult::kFrame) << cam.lastError().toString();
  std::printf("[gv-sim] reconnected %.2f s after restarting the simulator (%llu attempts)\n",
              static_cast<double>(monotonicNowNs() - restarted_ns) * 1e-9,
              static_cast<unsigned long long>(cam.stats().reconnect_attempts));
  const std::uint64_t after = f.meta.sequence;
  cam.requeue(f);
  EXPECT_EQ(cam.stats().reconnects, 1u);
  std::uint32_t dropped = 0;
  for (int i = 0; i < 30; ++i) {
    ASSERT_EQ(cam.dequeue(1'000'000'000, &f), DequeueResult::kFrame) << cam.lastError().toString();
    dropped += f.meta.dropped_before;
    cam.requeue(f);
  }
  // Drops right after a restart depend on the load of the machine, so they are reported, not
  // asserted; the no-drop acceptance run is ThreeHundredFramesAt70HzWithoutDrops.
  std::printf("[gv-sim] after the reconnect: 30 frames, %u dropped\n", dropped);
  EXPECT_GT(f.meta.sequence, after);
}

}  // namespace
}  // namespace flyvo::hal
