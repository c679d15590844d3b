// The real `flyvo` binary end to end on live synthetic flights:
//  - SIGINT mid-flight: clean exit (status 0), the summary printed, and a trajectory log whose
//    every line parses, with increasing timestamps, holding every pose the run reported;
//  - MAVLink to a loopback port the independent decoder (node-mavlink) listens on: every
//    datagram passes its CRC, and each ODOMETRY matches the run's own trajectory log.
//  - A bad configuration exits with status 2 and one message naming the key.
// The binary's path comes from CMake; under a cross build it runs through the emulator.

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "binary_command.h"
#include "config.h"
#include "flyvo/io/trajectory_io.h"
#include "flyvo/output/mavlink.h"
#include "flyvo_process.h"
#include "hang_guard.h"
#include "mavlink_decoder_client.h"

namespace flyvo::app {
namespace {

using testsupport::Clock;
using testsupport::FlyvoProcess;
using testsupport::readFile;
namespace fs = std::filesystem;

class FlyvoBinary : public testsupport::FlyvoTest {
 protected:
  void interruptMidFlight(int sig, bool threaded);
};

// Runs a long synthetic flight, sends `sig` once poses are on disk, and checks the shutdown.
void FlyvoBinary::interruptMidFlight(int sig, bool threaded) {
  const fs::path traj = dir_ / "trajectory.tum";
  const std::string config = writeConfig(
      "camera: {backend: synth, scenario: survey, duration_s: 60, paced: true}\n"
      "pipeline: {threaded: " +
      std::string(threaded ? "true" : "false") +
      ", flush_period_s: 0.5}\n"
      "outputs: {trajectory: trajectory.tum}\n");
  FlyvoProcess flyvo;
  ASSERT_TRUE(start(flyvo, config));
  // Mid-flight: once the log has poses on disk (flushed), and a little later still.
  const auto deadline = Clock::now() + testsupport::hangGuard(std::chrono::seconds(120));
  while (poseLines(traj) < 20) {
    ASSERT_TRUE(flyvo.running()) << "flyvo ended before flying:\n" << out() << err();
    ASSERT_LT(Clock::now(), deadline) << "no poses in the log in time:\n" << out() << err();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  ASSERT_TRUE(flyvo.running()) << "the 60 s flight ended before the signal";
  flyvo.signal(sig);
  const int status = flyvo.wait(Clock::now() + testsupport::hangGuard(std::chrono::seconds(60)));
  ASSERT_NE(status, -1) << "flyvo did not stop in time after the signal";
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  EXPECT_EQ(WEXITSTATUS(status), 0) << err();
  EXPECT_NE(out().find(sig == SIGINT ? "flyvo: stopped by SIGINT" : "flyvo: stopped by SIGTERM"), std::string::npos)
      << out();
  EXPECT_NE(out().find("pipeline: capture-to-pose latency p50 "), std::string::npos) << out();
  EXPECT_NE(out().find(" frames captured, "), std::string::npos) << out();

  // Complete and parseable: whole lines only, each one read by the TUM reader (which refuses
  // a malformed line and time going backwards), and every pose the run logged is there.
  const std::string text = readFile(traj);
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  auto poses = io::readTum(traj.string());
  ASSERT_TRUE(poses) << poses.status().toString();
  ASSERT_GT(poses->size(), 20u);
  for (std::size_t i = 1; i < poses->size(); ++i) EXPECT_GT((*poses)[i].t_ns, (*poses)[i - 1].t_ns);
  EXPECT_EQ(static_cast<long long>(poses->size()), reported("trajectory log: ")) << out();
  // Stopped mid-flight: far fewer poses than the 60 s flight has frames.
  EXPECT_LT(poses->size(), 60u * 70u / 2);
}

TEST_F(FlyvoBinary, SigintMidFlightLeavesCompleteTrajectoryLog) { interruptMidFlight(SIGINT, true); }

// The deterministic single-thread mode runs the flight inside start(): the signal must stop it too.
TEST_F(FlyvoBinary, SigtermStopsTheSingleThreadMode) { interruptMidFlight(SIGTERM, false); }

// The handlers are main()'s first step: a SIGINT as soon as flyvo catches it, before the
// configuration is read and long before the camera and the pipeline exist, ends the run
// cleanly (exit status 0, reported), not by the signal's default action.
TEST_F(FlyvoBinary, SigintAtStartUpStopsCleanly) {
  // Under an emulator, /proc shows the emulator's own handlers, not flyvo's.
  if (testsupport::runsUnderEmulation()) GTEST_SKIP() << "SigCgt is the emulator's";
  const std::string config = writeConfig(
      "camera: {backend: synth, scenario: survey, duration_s: 60, paced: true}\n"
      "pipeline: {threaded: true}\n");
  FlyvoProcess flyvo;
  const auto t0 = Clock::now();
  ASSERT_TRUE(start(flyvo, config));
  // SigCgt: the mask of signals with a handler; SIGINT is bit SIGINT - 1.
  const std::string status_path = "/proc/" + std::to_string(flyvo.pid()) + "/status";
  const auto caught = [&] {
    std::ifstream in(status_path);
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("SigCgt:", 0) == 0) return ((std::stoull(line.substr(7), nullptr, 16) >> (SIGINT - 1)) & 1u) != 0;
    }
    return false;
  };
  const auto deadline = Clock::now() + testsupport::hangGuard(std::chrono::seconds(30));
  while (!caught()) {
    ASSERT_TRUE(flyvo.running()) << "flyvo ended before its handler was seen:\n" << out() << err();
    ASSERT_LT(Clock::now(), deadline);
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  flyvo.signal(SIGINT);
  const double signalled_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const int status = flyvo.wait(Clock::now() + testsupport::hangGuard(std::chrono::seconds(60)));
  ASSERT_NE(status, -1) << "flyvo did not stop in time after the signal";
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  EXPECT_EQ(WEXITSTATUS(status), 0) << err();
  EXPECT_NE(out().find("flyvo: stopped by SIGINT"), std::string::npos) << out();
  EXPECT_NE(out().find(" frames captured, "), std::string::npos) << out();
  std::printf("SIGINT sent %.3f s after the start\n", signalled_s);
}

TEST_F(FlyvoBinary, MavlinkStreamPassesIndependentDecoderAndMatchesLog) {
  std::string why_not;
  const auto node = testsupport::findDecoder(&why_not);
  if (!node) GTEST_SKIP() << why_not;
  testsupport::DecoderProcess decoder;
  // Exits by itself only after a huge count or 10 minutes; the test stops it when done.
  ASSERT_TRUE(decoder.start(*node, testsupport::decoderScript(), 1 << 30,
                            testsupport::hangGuard(std::chrono::milliseconds(600000))));
  const auto deadline = Clock::now() + testsupport::hangGuard(std::chrono::seconds(240));
  const int port = testsupport::waitForDecoderPort(decoder, deadline);
  ASSERT_GT(port, 0) << "decoder did not report its port";

  const std::string config = writeConfig(
      "camera: {backend: synth, scenario: survey, duration_s: 3, paced: true}\n"
      "outputs:\n"
      "  trajectory: trajectory.tum\n"
      "  mavlink: {enabled: true, address: 127.0.0.1, port: " +
      std::to_string(port) + ", system_id: 9, vision_position_estimate: true}\n");
  auto parsed = loadConfig(config);  // the convention the binary uses, from the same file
  ASSERT_TRUE(parsed) << parsed.status().toString();
  output::mavlink::FrameConvention conv;
  conv.T_frd_cam = parsed->outputs.mavlink.T_frd_cam;
  conv.R_ned_w = conv.T_frd_cam.rotationMatrix();  // world_frame first_camera

  FlyvoProcess flyvo;
  ASSERT_TRUE(start(flyvo, config));
  const int status = flyvo.wait(deadline);
  ASSERT_NE(status, -1) << "flyvo did not finish a 3 s flight in time";
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0) << out() << err();
  const std::string o = out();
  unsigned long long odo = 0, vpe = 0, hb = 0, failures = 0;
  const auto at = o.find("mavlink sent: ");
  ASSERT_NE(at, std::string::npos) << o;
  ASSERT_EQ(
      std::sscanf(o.c_str() + at, "mavlink sent: %llu ODOMETRY, %llu VISION_POSITION_ESTIMATE, %llu HEARTBEAT, %llu",
                  &odo, &vpe, &hb, &failures),
      4)
      << o;
  EXPECT_EQ(failures, 0u);
  ASSERT_GT(odo, 50u) << "the flight produced few poses:\n" << o << err();
  EXPECT_EQ(vpe, odo);
  EXPECT_GE(hb, 3u);  // 1 Hz over a 3 s flight paced in real time

  std::map<int, testsupport::JsonObject> decoded;
  const std::size_t total = odo + vpe + hb;
  while (decoded.size() < total) {
    auto line = decoder.readLine(Clock::now() + testsupport::hangGuard(std::chrono::seconds(20)));
    ASSERT_TRUE(line) << "decoder saw " << decoded.size() << " of " << total << " datagrams";
    testsupport::JsonReader r(*line);
    auto obj = r.object();
    if (obj && obj->count("i")) decoded[static_cast<int>(testsupport::num(*obj, "i"))] = std::move(*obj);
  }

  auto traj = io::readTum((dir_ / "trajectory.tum").string());
  ASSERT_TRUE(traj) << traj.status().toString();
  ASSERT_EQ(traj->size(), odo);
  std::map<std::uint64_t, std::size_t> by_usec;
  for (std::size_t i = 0; i < traj->size(); ++i) by_usec[static_cast<std::uint64_t>((*traj)[i].t_ns / 1000)] = i;

  unsigned long long seen_odo = 0, with_velocity = 0;
  int expected_seq = -1;
  for (const auto& [i, d] : decoded) {
    ASSERT_EQ(d.count("rejected"), 0u) << "datagram " << i << " rejected: " << testsupport::str(d, "rejected");
    EXPECT_EQ(static_cast<int>(testsupport::num(d, "sysid")), 9);
    const int seq = static_cast<int>(testsupport::num(d, "seq"));
    if (expected_seq >= 0) {
      EXPECT_EQ(seq, expected_seq) << "datagram " << i;
    }
    expected_seq = (seq + 1) % 256;
    const int msgid = static_cast<int>(testsupport::num(d, "msgid"));
    ASSERT_TRUE(msgid == 0 || msgid == 102 || msgid == 331) << msgid;
    if (msgid != 331) continue;
    ++seen_odo;
    const std::uint64_t usec = std::stoull(testsupport::str(d, "time_usec"));
    const auto it = by_usec.find(usec);
    ASSERT_NE(it, by_usec.end()) << "ODOMETRY at " << usec << " us is not in the trajectory log";
    const std::size_t k = it->second;
    const SE3 T_ned_b = output::mavlink::bodyPoseNed((*traj)[k].T_w_c, conv);
    const Eigen::Vector3d p(testsupport::num(d, "x"), testsupport::num(d, "y"), testsupport::num(d, "z"));
    EXPECT_LT((p - T_ned_b.translation()).norm(), 1e-5 * std::max(1.0, p.norm())) << "datagram " << i;
    const auto& q = d.at("q").items;
    ASSERT_EQ(q.size(), 4u);
    const Eigen::Quaterniond qd(q[0].number, q[1].number, q[2].number, q[3].number);
    EXPECT_GT(std::abs(qd.dot(T_ned_b.unitQuaternion())), 1.0 - 1e-6) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(testsupport::num(d, "frame_id")), output::mavlink::kMavFrameLocalNed);
    EXPECT_EQ(static_cast<int>(testsupport::num(d, "child_frame_id")), output::mavlink::kMavFrameBodyFrd);
    if (d.at("vx").kind == testsupport::JsonValue::Kind::kNull) continue;
    // A velocity was sent: it is the body-frame difference with the previous logged pose.
    ASSERT_GT(k, 0u) << "velocity on the first pose";
    const SE3 T_prev = output::mavlink::bodyPoseNed((*traj)[k - 1].T_w_c, conv);
    const double dt = static_cast<double>((*traj)[k].t_ns - (*traj)[k - 1].t_ns) * 1e-9;
    const Eigen::Vector3d v_b =
        T_ned_b.rotationMatrix().transpose() * (T_ned_b.translation() - T_prev.translation()) / dt;
    const Eigen::Vector3d v(testsupport::num(d, "vx"), testsupport::num(d, "vy"), testsupport::num(d, "vz"));
    EXPECT_LT((v - v_b).norm(), 1e-3 * std::max(1.0, v_b.norm())) << "datagram " << i;
    ++with_velocity;
  }
  EXPECT_EQ(seen_odo, odo);
  EXPECT_GT(with_velocity, odo / 2);
}

TEST_F(FlyvoBinary, BadConfigExitsWithStatusTwoAndNamesTheKey) {
  const std::string config = writeConfig("camera:\n  backend: synth\ntracker:\n  min_inliers: 2\n");
  FlyvoProcess flyvo;
  ASSERT_TRUE(start(flyvo, config));
  const int status = flyvo.wait(Clock::now() + testsupport::hangGuard(std::chrono::seconds(60)));
  ASSERT_NE(status, -1);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  const std::string e = err();
  EXPECT_NE(e.find("flyvo.yaml:4:16: tracker.min_inliers: 2 is out of range"), std::string::npos) << e;
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << "one message:\n" << e;
}

TEST_F(FlyvoBinary, PrintConfigShowsEveryKeyAndExits) {
  const std::string config = writeConfig("camera: {backend: synth, seed: 5}\n");
  FlyvoProcess flyvo;
  ASSERT_TRUE(flyvo.start({"--config", config, "--print-config"}, dir_ / "stdout.txt", dir_ / "stderr.txt"));
  const int status = flyvo.wait(Clock::now() + testsupport::hangGuard(std::chrono::seconds(60)));
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << err();
  // What it prints is a configuration that loads back to the same values.
  const fs::path printed = dir_ / "printed.yaml";
  std::ofstream(printed) << out();
  auto back = loadConfig(printed.string());
  ASSERT_TRUE(back) << back.status().toString() << "\n" << out();
  EXPECT_EQ(back->camera.seed, 5);
  EXPECT_NE(out().find("tracker:\n  pyramid_levels: 5"), std::string::npos) << out();
}

}  // namespace
}  // namespace flyvo::app
