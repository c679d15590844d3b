// The real `flyvo` binary on the Aravis backend, end to end against Aravis's GigE Vision
// simulator (arv-fake-gv-camera-0.8) over real UDP. The test process moves into a network
// namespace of its own before main(); the simulator and flyvo, spawned from it, share it, so no
// packet leaves the test. Skipped, with the reason, where network namespaces are not permitted.
//
// The simulator's image is a diagonal ramp, not trackable terrain: the poses may all be invalid.
// What is checked is the plumbing: camera -> pipeline -> sinks -> clean SIGINT shutdown with the
// perf summary, and a trajectory log that parses.

#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "flyvo/io/trajectory_io.h"
#include "flyvo_process.h"
#include "gv_simulator.h"
#include "hang_guard.h"

namespace flyvo::app {
namespace {

using testsupport::Clock;
using testsupport::FlyvoProcess;
using testsupport::hangGuard;
namespace fs = std::filesystem;

std::string g_namespace_error;
const bool g_in_namespace = testsupport::enterPrivateNetwork(&g_namespace_error);

// Bytes received on the loopback interface of this network namespace so far (/proc/net/dev):
// the GigE Vision stream from the simulator to flyvo, with the small control traffic.
unsigned long long loopbackReceivedBytes() {
  std::ifstream in("/proc/net/dev");
  for (std::string line; std::getline(in, line);) {
    const auto name = line.find_first_not_of(' ');
    if (name == std::string::npos || line.compare(name, 3, "lo:") != 0) continue;
    return std::strtoull(line.c_str() + name + 3, nullptr, 10);
  }
  return 0;
}

class FlyvoAravis : public testsupport::FlyvoTest {
 protected:
  void SetUp() override {
    if (!g_in_namespace) GTEST_SKIP() << "no private network namespace: " << g_namespace_error;
    FlyvoTest::SetUp();
    ASSERT_TRUE(sim_.start()) << "cannot start " << testsupport::kGvSimulator
                              << " (package aravis-tools, see scripts/setup.sh)";
    ASSERT_TRUE(testsupport::GvSimulator::waitForGvcpPort(hangGuard(std::chrono::seconds(10))))
        << testsupport::kGvSimulator << " did not bind the GVCP port";
  }
  testsupport::GvSimulator sim_;
};

TEST_F(FlyvoAravis, RunsOnTheSimulatorAndStopsCleanlyOnSigint) {
  // 752x480 like an MT9V034 module; the simulator adopts the requested size.
  std::ofstream(dir_ / "camera.yaml") << "%YAML:1.0\n---\n"
                                         "width: 752\nheight: 480\ncamera_model: pinhole\n"
                                         "distortion_model: none\nintrinsics: [ 460.0, 460.0, 376.0, 240.0 ]\n";
  const std::string config = writeConfig(
      "camera:\n"
      "  backend: aravis\n"
      "  device: " +
      std::string(testsupport::kGvSimulatorAddress) +
      "\n"
      "  calibration: camera.yaml\n"
      "  pixel_format: gray8\n"
      "  fps: 70\n"
      "  buffer_count: 16\n"
      "  exposure_us: 8000   # the simulator's ramp scales with exposure: shorter is black\n"
      "pipeline: {threaded: true, flush_period_s: 0.5}\n"
      "outputs: {trajectory: trajectory.tum}\n");
  FlyvoProcess flyvo;
  ASSERT_TRUE(start(flyvo, config));
  // The log is opened once the camera is configured, right before the pipeline starts; under
  // the sanitizers that start-up takes longer than the streaming below.
  const auto up_by = Clock::now() + hangGuard(std::chrono::seconds(120));
  while (!fs::exists(dir_ / "trajectory.tum")) {
    ASSERT_TRUE(flyvo.running()) << "flyvo ended during start-up:\n" << out() << err();
    ASSERT_LT(Clock::now(), up_by) << "flyvo did not open its log in time:\n" << out() << err();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // Streaming until the loopback has carried the image bytes of kFrames frames (the simulator
  // sends nothing before flyvo starts the acquisition); flyvo must still be running then (a
  // camera failure ends it early).
  constexpr unsigned long long kFrames = 100, kFrameBytes = 752 * 480;
  const unsigned long long start_bytes = loopbackReceivedBytes();
  const auto streamed_by = Clock::now() + hangGuard(std::chrono::seconds(60));
  while (loopbackReceivedBytes() - start_bytes < kFrames * kFrameBytes) {
    ASSERT_TRUE(flyvo.running()) << "flyvo ended before the signal:\n" << out() << err();
    ASSERT_LT(Clock::now(), streamed_by) << "the simulator did not stream " << kFrames << " frames:\n"
                                         << out() << err();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(flyvo.running()) << "flyvo ended before the signal:\n" << out() << err();
  flyvo.signal(SIGINT);
  const int status = flyvo.wait(Clock::now() + hangGuard(std::chrono::seconds(30)));
  ASSERT_NE(status, -1) << "flyvo did not stop after SIGINT:\n" << out() << err();
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << "\n"
                                 << out() << err();
  EXPECT_EQ(WEXITSTATUS(status), 0) << out() << err();
  const std::string o = out();
  std::printf("%s", o.substr(o.find("flyvo: stopped by")).c_str());
  EXPECT_NE(o.find("flyvo: stopped by SIGINT"), std::string::npos) << o;

  // The perf summary: the counter line, the latency line and the per-stage table.
  const auto at = o.find("pipeline: ", o.find("flyvo: stopped by"));
  ASSERT_NE(at, std::string::npos) << o;
  unsigned long long captured = 0, processed = 0, tracked = 0, skipped = 0, stale = 0, no_slot = 0, gaps = 0,
                     errors = 0;
  ASSERT_EQ(std::sscanf(o.c_str() + at,
                        "pipeline: %llu frames captured, %llu processed, %llu tracked (a pose output), %llu skipped "
                        "(unreadable), dropped: %llu stale, %llu no free slot, %llu by the camera; %llu camera errors",
                        &captured, &processed, &tracked, &skipped, &stale, &no_slot, &gaps, &errors),
            8)
      << o;
  EXPECT_GT(captured, 0u) << "no frame reached the pipeline from the simulator:\n" << o << err();
  EXPECT_GT(processed, 0u) << o;
  EXPECT_LE(tracked, processed + 1) << o;  // + 1: the initialiser's reference frame
  // Nothing vanished silently: each captured frame was processed or counted as dropped.
  EXPECT_EQ(captured, processed + stale + no_slot) << o;
  EXPECT_EQ(errors, 0u) << o << err();
  EXPECT_NE(o.find("pipeline: capture-to-pose latency p50 "), std::string::npos) << o;
  for (const char* stage : {"capture", "track", "latency"}) {
    EXPECT_NE(o.find(std::string("\n") + stage + " "), std::string::npos) << "no perf row '" << stage << "':\n" << o;
  }

  // The log: whole lines, each a comment or a pose the TUM reader accepts, as many as reported.
  const long long logged = reported("trajectory log: ");
  ASSERT_GE(logged, 0) << o;
  const fs::path traj = dir_ / "trajectory.tum";
  ASSERT_TRUE(fs::exists(traj));
  EXPECT_EQ(poseLines(traj), logged);
  // "Tracked" is a pose output: each one is in the log (the simulator's ramp may give none).
  EXPECT_EQ(static_cast<unsigned long long>(logged), tracked) << o;
  if (logged > 0) {
    auto poses = io::readTum(traj.string());
    ASSERT_TRUE(poses) << poses.status().toString();
    EXPECT_EQ(static_cast<long long>(poses->size()), logged);
  }
}

}  // namespace
}  // namespace flyvo::app
