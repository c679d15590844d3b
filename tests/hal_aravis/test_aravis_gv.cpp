// The Aravis backend against Aravis's GigE Vision simulator (arv-fake-gv-camera-0.8) over real
// UDP on loopback. The whole test process moves into a network namespace of its own before
// main() (and before Aravis starts any thread), so the simulator and every packet — discovery
// broadcasts included — stay inside it. The simulator is started and stopped by PID.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>

#include "flyvo/core/clock.h"
#include "flyvo/hal/aravis/aravis_camera.h"
#include "gv_simulator.h"
#include "gv_stream.h"
#include "hang_guard.h"

namespace flyvo::hal {
namespace {

using Simulator = testsupport::GvSimulator;
using flyvo::testsupport::hangGuardNs;

// Set before main(): empty when the process is in its own namespace with loopback up.
std::string g_namespace_error;
const bool g_in_namespace = testsupport::enterPrivateNetwork(&g_namespace_error);

constexpr const char* kSimulator = testsupport::kGvSimulator;
constexpr const char* kAddress = testsupport::kGvSimulatorAddress;

class HalAravisGv : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!g_in_namespace) GTEST_SKIP() << "no private network namespace: " << g_namespace_error;
    ASSERT_TRUE(sim_.start()) << "cannot start " << kSimulator << " (package aravis-tools, see scripts/setup.sh)";
  }
  static AravisOptions byIp() { return testsupport::gvByIp(); }
  static StreamConfig vga70() { return testsupport::gvVga70(); }
  static ConfigResult configureWithRetry(AravisCamera& cam, StreamConfig& s) {
    return testsupport::gvConfigureWithRetry(cam, s);
  }
  Simulator sim_;
};

// What the simulator stream guarantees whatever the machine's load: every frame handed out is
// complete, has the configured shape, is the simulator's diagonal ramp (not black, constant
// along each anti-diagonal), comes later than the one before, and every gap in the sequence is
// counted as a drop, in the frame and in the stats alike. Whether 70 Hz arrives without drops
// is a matter of timing; bench/hal/bench_aravis_gv.cpp measures it.
TEST_F(HalAravisGv, FramesArriveCompleteInOrderWithTheRampAndCountedDrops) {
  AravisCamera cam(byIp());
  StreamConfig s = vga70();
  const ConfigResult r = configureWithRetry(cam, s);
  ASSERT_NE(r.status, ConfigStatus::kInvalid) << r.message;
  ASSERT_TRUE(cam.start().isOk()) << cam.lastError().toString();
  const AravisStats before = cam.stats();

  constexpr int kFrames = 100;
  std::uint64_t dropped = 0, prev_sequence = 0;
  std::int64_t prev_t_ns = 0;
  int uncounted_gaps = 0, bad_shape = 0, bad_time = 0, not_ramp = 0, black = 0, flat = 0;
  for (int i = 0; i < kFrames; ++i) {
    FrameView f;
    const DequeueResult d = cam.dequeue(hangGuardNs(2'000'000'000), &f);
    ASSERT_EQ(d, DequeueResult::kFrame) << "frame " << i << ": " << cam.lastError().toString();
    if (i > 0) {
      uncounted_gaps += f.meta.sequence != prev_sequence + 1 + f.meta.dropped_before;
      bad_time += f.meta.t_ns <= prev_t_ns;
      dropped += f.meta.dropped_before;
    }
    prev_sequence = f.meta.sequence;
    prev_t_ns = f.meta.t_ns;
    bad_time += f.meta.t_ns > f.meta.t_received_ns;
    bad_shape += f.gray8.width != s.width || f.gray8.height != s.height || f.gray8.data == nullptr ||
                 !f.gray16.empty() || f.meta.buffer_index < 0 || f.meta.buffer_index >= s.buffer_count;
    if (f.gray8.data != nullptr) {
      long sum = 0;
      int samples = 0;
      std::uint8_t lo = 255, hi = 0;
      for (int y = 0; y + 1 < f.gray8.height; y += 7)
        for (int x = 0; x + 1 < f.gray8.width; x += 7) {
          const std::uint8_t v = f.gray8.at(x, y);
          not_ramp += f.gray8.at(x + 1, y) != f.gray8.at(x, y + 1);
          sum += v;
          lo = std::min(lo, v);
          hi = std::max(hi, v);
          ++samples;
        }
      black += sum <= 5L * samples;
      flat += lo == hi;
    }
    cam.requeue(f);
  }
  const AravisStats& after = cam.stats();
  EXPECT_EQ(uncounted_gaps, 0);
  EXPECT_EQ(bad_time, 0);
  EXPECT_EQ(bad_shape, 0);
  EXPECT_EQ(not_ramp, 0) << "the image is not the simulator's diagonal ramp";
  EXPECT_EQ(black, 0) << "frames are black: exposure too short for the simulator's ramp";
  EXPECT_EQ(flat, 0) << "frames of one grey level are no ramp";
  EXPECT_EQ(after.frames - before.frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(after.dropped - before.dropped, dropped) << "the stats and the frames disagree on the drops";
  std::printf("[gv-sim] %d frames, %llu dropped, %llu incomplete (reported, not asserted: timing)\n", kFrames,
              static_cast<unsigned long long>(dropped),
              static_cast<unsigned long long>(after.incomplete - before.incomplete));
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
      ASSERT_EQ(cam.dequeue(hangGuardNs(1'000'000'000), &f), DequeueResult::kFrame)
          << "round " << round << " frame " << i;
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
      d = cam.dequeue(hangGuardNs(3'000'000'000), &f);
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
    ASSERT_EQ(cam.dequeue(hangGuardNs(1'000'000'000), &f), DequeueResult::kFrame);
    cam.requeue(f);
  }
  sim_.stop(SIGKILL);
  const std::int64_t killed_ns = nowNs();
  DequeueResult d = DequeueResult::kFrame;
  int calls = 0;
  // Each call is bounded by its timeout, so a hang shows as a failure here, not a stuck test.
  for (; calls < 100 && d != DequeueResult::kDisconnected; ++calls) {
    FrameView f;
    d = cam.dequeue(200'000'000, &f);
    if (d == DequeueResult::kFrame) cam.requeue(f);  // frames already in flight
  }
  const double detect_s = static_cast<double>(nowNs() - killed_ns) * 1e-9;
  ASSERT_EQ(d, DequeueResult::kDisconnected) << "no disconnect reported " << detect_s << " s after the kill";
  const Status err = cam.lastError();
  EXPECT_EQ(err.code(), Errc::kDisconnected);
  EXPECT_NE(err.message().find("disconnected"), std::string::npos) << err.message();
  EXPECT_NE(err.message().find(kAddress), std::string::npos) << err.message();
  std::printf("[gv-sim] kill detected after %.2f s: %s\n", detect_s, err.toString().c_str());

  // While it is gone, calls keep returning (reopen attempts run on the backend's worker
  // thread); how long each takes is measured by bench/hal/bench_aravis_gv.cpp.
  FrameView f;
  for (int i = 0; i < 10; ++i) EXPECT_EQ(cam.dequeue(200'000'000, &f), DequeueResult::kDisconnected);

  const std::int64_t restarted_ns = nowNs();
  ASSERT_TRUE(sim_.start());
  d = DequeueResult::kDisconnected;
  for (int i = 0; i < 150 && d != DequeueResult::kFrame; ++i) d = cam.dequeue(200'000'000, &f);
  ASSERT_EQ(d, DequeueResult::kFrame) << cam.lastError().toString();
  std::printf("[gv-sim] reconnected %.2f s after restarting the simulator (%llu attempts)\n",
              static_cast<double>(nowNs() - restarted_ns) * 1e-9,
              static_cast<unsigned long long>(cam.stats().reconnect_attempts));
  const std::uint64_t after = f.meta.sequence;
  cam.requeue(f);
  EXPECT_EQ(cam.stats().reconnects, 1u);
  std::uint32_t dropped = 0;
  for (int i = 0; i < 30; ++i) {
    ASSERT_EQ(cam.dequeue(hangGuardNs(1'000'000'000), &f), DequeueResult::kFrame) << cam.lastError().toString();
    dropped += f.meta.dropped_before;
    cam.requeue(f);
  }
  // Drops right after a restart depend on the load of the machine, so they are reported, not
  // asserted; bench/hal/bench_aravis_gv.cpp measures drops at 70 Hz.
  std::printf("[gv-sim] after the reconnect: 30 frames, %u dropped\n", dropped);
  EXPECT_GT(f.meta.sequence, after);
}

// A test process that dies without stopping its simulator (a sanitizer abort, a crash, ctest's
// timeout) takes the simulator with it: a process in between plays the dying test.
TEST(HalAravisGvSimulator, DiesWithTheProcessThatStartedIt) {
  if (!g_in_namespace) GTEST_SKIP() << "no private network namespace: " << g_namespace_error;
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t test_pid = fork();
  ASSERT_GE(test_pid, 0);
  if (test_pid == 0) {
    close(fds[0]);
    Simulator sim;
    const pid_t sim_pid = sim.start() ? sim.pid() : -1;
    (void)!write(fds[1], &sim_pid, sizeof sim_pid);
    _exit(0);  // no destructor: the simulator is never stopped
  }
  close(fds[1]);
  pid_t sim_pid = -1;
  ASSERT_EQ(read(fds[0], &sim_pid, sizeof sim_pid), static_cast<ssize_t>(sizeof sim_pid));
  close(fds[0]);
  int status = 0;
  ASSERT_EQ(waitpid(test_pid, &status, 0), test_pid);
  ASSERT_GT(sim_pid, 0) << "cannot start " << kSimulator;
  // Gone, or a zombie left for init to reap: either way no longer running.
  const auto running = [sim_pid] {
    std::ifstream stat("/proc/" + std::to_string(sim_pid) + "/stat");
    std::string line;
    if (!std::getline(stat, line)) return false;
    const auto close_paren = line.rfind(')');
    return close_paren != std::string::npos && close_paren + 2 < line.size() && line[close_paren + 2] != 'Z' &&
           line[close_paren + 2] != 'X';
  };
  bool alive = true;
  for (int i = 0; i < 100 && alive; ++i) {
    alive = running();
    if (alive) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (alive) kill(sim_pid, SIGKILL);
  EXPECT_FALSE(alive) << kSimulator << " (pid " << sim_pid << ") outlived the process that started it";
}

}  // namespace
}  // namespace flyvo::hal
