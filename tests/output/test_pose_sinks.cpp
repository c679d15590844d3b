// Pose sinks: the TUM log (buffered, read back by flyvo::io::readTum, whole lines after every
// flush) and the MAVLink sink (frames parsed back, heartbeat rate, body-frame velocity), both
// allocation-free per pose.

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/io/trajectory_io.h"
#include "flyvo/output/mavlink.h"
#include "flyvo/output/pose_sinks.h"
#include "pose_stream.h"
#include "temp_dir.h"

namespace flyvo::output {
namespace {

namespace fs = std::filesystem;
using testsupport::makePoseStream;
using testsupport::PoseStreamOptions;

TEST(TumLogSink, ReadsBackExactlyThroughReadTum) {
  const fs::path dir = testsupport::scratchDir("tum");
  const std::string path = (dir / "trajectory.tum").string();
  const auto poses = makePoseStream({.lost_from = 50, .lost_to = 60});
  auto sink = TumLogSink::open(path);
  ASSERT_TRUE(sink) << sink.status().toString();
  for (const auto& p : poses) (*sink)->onPose(p);
  (*sink)->flush();

  auto traj = io::readTum(path);
  ASSERT_TRUE(traj) << traj.status().toString();
  ASSERT_EQ(traj->size(), poses.size() - 10);
  EXPECT_EQ((*sink)->stats().lines, poses.size() - 10);
  EXPECT_EQ((*sink)->stats().skipped_invalid, 10u);
  std::size_t j = 0;
  for (const auto& p : poses) {
    if (!p.pose_valid) continue;
    const StampedPose& s = (*traj)[j++];
    EXPECT_EQ(s.t_ns, p.t_ns);
    // Shortest round-trip digits: the numbers come back bit for bit.
    for (int i = 0; i < 3; ++i) EXPECT_EQ(s.T_w_c.translation()[i], p.p_w_c[i]) << "pose " << j;
    const Eigen::Quaterniond q = s.T_w_c.unitQuaternion();
    EXPECT_NEAR(std::abs(q.dot(poseOf(p).unitQuaternion())), 1.0, 1e-15);
  }
}

TEST(TumLogSink, FileHoldsWholeLinesUpToTheLastFlushOnly) {
  const fs::path dir = testsupport::scratchDir("flush");
  const fs::path path = dir / "t.tum";
  const auto poses = makePoseStream({});
  auto sink = TumLogSink::open(path.string());
  ASSERT_TRUE(sink) << sink.status().toString();
  for (int k = 0; k < 70; ++k) (*sink)->onPose(poses[static_cast<std::size_t>(k)]);
  // Buffered: nothing but the header reached the file yet.
  EXPECT_EQ(testsupport::readFile(path), "# timestamp(s) tx ty tz qx qy qz qw\n");
  (*sink)->flush();
  for (int k = 70; k < 100; ++k) (*sink)->onPose(poses[static_cast<std::size_t>(k)]);
  // As a crash would leave it: the first second complete, the rest not there at all.
  const std::string text = testsupport::readFile(path);
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  auto traj = io::readTum(path.string());
  ASSERT_TRUE(traj) << traj.status().toString();
  EXPECT_EQ(traj->size(), 70u);
  EXPECT_EQ(traj->back().t_ns, poses[69].t_ns);
  EXPECT_TRUE((*sink)->status());
}

TEST(TumLogSink, FullBufferIsWrittenEarlyNotDropped) {
  const fs::path dir = testsupport::scratchDir("small");
  const std::string path = (dir / "t.tum").string();
  const auto poses = makePoseStream({});
  {
    auto sink = TumLogSink::open(path, 2 * TumLogSink::kMaxLineBytes);
    ASSERT_TRUE(sink) << sink.status().toString();
    for (const auto& p : poses) (*sink)->onPose(p);
    EXPECT_GT((*sink)->stats().writes, 50u);
  }  // the destructor flushes the rest
  auto traj = io::readTum(path);
  ASSERT_TRUE(traj) << traj.status().toString();
  EXPECT_EQ(traj->size(), poses.size());
}

TEST(TumLogSink, WorldResetIsMarkedAndTimeMustIncrease) {
  const fs::path dir = testsupport::scratchDir("reset");
  const std::string path = (dir / "t.tum").string();
  auto poses = makePoseStream({.frames = 40, .reset_at = 20});
  poses[30].t_ns = poses[29].t_ns;  // a repeated stamp cannot go into a TUM file
  auto sink = TumLogSink::open(path);
  ASSERT_TRUE(sink);
  for (const auto& p : poses) (*sink)->onPose(p);
  (*sink)->flush();
  EXPECT_EQ((*sink)->stats().world_resets, 1u);
  EXPECT_EQ((*sink)->stats().skipped_time, 1u);
  EXPECT_NE(testsupport::readFile(path).find("# reset_counter 1: new world frame\n"), std::string::npos);
  auto traj = io::readTum(path);
  ASSERT_TRUE(traj) << traj.status().toString();
  EXPECT_EQ(traj->size(), 39u);
}

TEST(TumLogSink, NoAllocationPerPose) {
  const fs::path dir = testsupport::scratchDir("alloc");
  auto sink = TumLogSink::open((dir / "t.tum").string());
  ASSERT_TRUE(sink);
  const auto poses = makePoseStream({});
  testsupport::AllocWatch watch;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    (*sink)->onPose(poses[k]);
    if (k % 70 == 69) (*sink)->flush();
  }
  EXPECT_EQ(watch.allocations(), 0u);
}

TEST(TumLogSink, UnwritableFolderIsNamed) {
  auto sink = TumLogSink::open("/nonexistent-flyvo-dir/t.tum");
  ASSERT_FALSE(sink);
  EXPECT_NE(sink.status().message().find("/nonexistent-flyvo-dir/t.tum"), std::string::npos);
  EXPECT_EQ(sink.status().code(), Errc::kNotFound);
}

// ---- MAVLink ---------------------------------------------------------------------------

// A UDP socket on 127.0.0.1 that collects datagrams.
class UdpReceiver {
 public:
  UdpReceiver() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    int big = 4 << 20;
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &big, sizeof big);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      socklen_t len = sizeof a;
      ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
      port_ = ntohs(a.sin_port);
    }
  }
  ~UdpReceiver() { ::close(fd_); }
  std::uint16_t port() const { return port_; }
  std::vector<std::vector<std::uint8_t>> drain() {
    std::vector<std::vector<std::uint8_t>> out;
    std::uint8_t buf[2048];
    for (;;) {
      const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
      if (n <= 0) break;
      out.emplace_back(buf, buf + n);
    }
    return out;
  }

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
};

std::int64_t g_fake_now_ns = 0;
std::int64_t fakeClock() { return g_fake_now_ns; }

MavlinkSinkConfig testConfig(std::uint16_t port) {
  MavlinkSinkConfig c;
  c.udp.dest_ip = "127.0.0.1";
  c.udp.dest_port = port;
  c.udp.bind_ip = "127.0.0.1";
  c.system_id = 7;
  c.vision_position_estimate = true;
  c.clock = &fakeClock;
  Eigen::Matrix3d R_b_c;
  R_b_c << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // downward, image top forward
  c.convention.T_frd_cam = SE3(R_b_c, Eigen::Vector3d(0.05, 0.0, 0.02));
  c.convention.R_ned_w = R_b_c;  // world = first camera, body level at start
  return c;
}

TEST(MavlinkSink, StreamParsesWithHeartbeatAtOneHertz) {
  UdpReceiver rx;
  ASSERT_GT(rx.port(), 0);
  auto sink = MavlinkSink::create(testConfig(rx.port()));
  ASSERT_TRUE(sink) << sink.status().toString();
  PoseStreamOptions o;
  o.lost_from = 100;
  o.lost_to = 110;
  const auto poses = makePoseStream(o);  // 3 s
  std::vector<std::vector<std::uint8_t>> got;
  for (const auto& p : poses) {
    g_fake_now_ns = p.t_pose_ns;
    (*sink)->onPose(p);
    for (auto& d : rx.drain()) got.push_back(std::move(d));
  }
  for (auto& d : rx.drain()) got.push_back(std::move(d));
  const int valid = static_cast<int>(poses.size()) - 10;
  EXPECT_EQ((*sink)->stats().heartbeats, 3u);  // t = 0, 1, 2 s of a 3 s stream
  EXPECT_EQ((*sink)->stats().odometry, static_cast<std::uint64_t>(valid));
  EXPECT_EQ((*sink)->stats().vision_position, static_cast<std::uint64_t>(valid));
  EXPECT_EQ((*sink)->stats().send_failures, 0u);
  ASSERT_EQ(got.size(), static_cast<std::size_t>(3 + 2 * valid));
  int heartbeats = 0, odometry = 0;
  std::uint8_t seq = 0;
  for (const auto& d : got) {
    auto f = mavlink::parseFrame(d);
    ASSERT_TRUE(f) << f.status().toString();
    EXPECT_EQ(f->frame_len, d.size());
    EXPECT_EQ(f->system_id, 7);
    EXPECT_EQ(f->component_id, mavlink::kMavCompIdVisualInertialOdometry);
    EXPECT_EQ(f->sequence, seq++);
    if (f->msgid == mavlink::kHeartbeatInfo.id) ++heartbeats;
    if (f->msgid == mavlink::kOdometryInfo.id) ++odometry;
  }
  EXPECT_EQ(heartbeats, 3);
  EXPECT_EQ(odometry, valid);

  // While lost the heartbeat goes on and says CRITICAL; flush() sends it without poses.
  g_fake_now_ns = poses.back().t_pose_ns + 2'000'000'000;
  output::PoseMsg lost = poses.back();
  lost.pose_valid = false;
  lost.state = static_cast<std::uint8_t>(output::PoseState::kLost);
  (*sink)->onPose(lost);
  auto after = rx.drain();
  ASSERT_EQ(after.size(), 1u);
  auto f = mavlink::parseFrame(after[0]);
  ASSERT_TRUE(f);
  mavlink::Heartbeat hb;
  ASSERT_TRUE(mavlink::unpack(*f, hb));
  EXPECT_EQ(hb.system_status, 5);  // MAV_STATE_CRITICAL
  g_fake_now_ns += 1'000'000'000;
  (*sink)->flush();
  EXPECT_EQ(rx.drain().size(), 1u);
}

TEST(MavlinkSink, BodyVelocityAndRatesByFiniteDifference) {
  const MavlinkSinkConfig c = testConfig(14550);
  const auto poses = makePoseStream({});
  const output::PoseMsg& a = poses[40];
  const output::PoseMsg& b = poses[41];
  const mavlink::Odometry first = MavlinkSink::makeOdometry(a, nullptr, c);
  EXPECT_TRUE(std::isnan(first.vx));
  EXPECT_TRUE(std::isnan(first.yawspeed));
  const mavlink::Odometry m = MavlinkSink::makeOdometry(b, &a, c);
  const SE3 Ta = mavlink::bodyPoseNed(poseOf(a), c.convention);
  const SE3 Tb = mavlink::bodyPoseNed(poseOf(b), c.convention);
  const double dt = static_cast<double>(b.t_ns - a.t_ns) * 1e-9;
  // Moving the earlier pose by the reported body twist for dt lands on the later one.
  const Eigen::Vector3d v_b(m.vx, m.vy, m.vz);
  const Eigen::Vector3d p_pred = Ta.translation() + Tb.rotationMatrix() * v_b * dt;
  EXPECT_LT((p_pred - Tb.translation()).norm(), 1e-6);
  const Eigen::Vector3d w_b(m.rollspeed, m.pitchspeed, m.yawspeed);
  const Eigen::Quaterniond q_pred = Ta.unitQuaternion() * expSO3(w_b * dt);
  EXPECT_GT(std::abs(q_pred.dot(Tb.unitQuaternion())), 1.0 - 1e-10);
  EXPECT_GT(v_b.norm(), 0.1);  // the stream does move
  EXPECT_EQ(m.reset_counter, b.reset_counter);
  EXPECT_EQ(m.quality, static_cast<std::int8_t>(std::lround(b.quality * 100.0f)));
  EXPECT_EQ(m.frame_id, mavlink::kMavFrameLocalNed);
  EXPECT_EQ(m.child_frame_id, mavlink::kMavFrameBodyFrd);

  // Across a world-frame reset there is no velocity.
  output::PoseMsg reset = b;
  reset.reset_counter = 1;
  EXPECT_TRUE(std::isnan(MavlinkSink::makeOdometry(reset, &a, c).vx));
}

TEST(MavlinkSink, NoAllocationPerPose) {
  UdpReceiver rx;
  auto sink = MavlinkSink::create(testConfig(rx.port()));
  ASSERT_TRUE(sink);
  const auto poses = makePoseStream({});
  testsupport::AllocWatch watch;
  for (const auto& p : poses) {
    g_fake_now_ns = p.t_pose_ns;
    (*sink)->onPose(p);
  }
  (*sink)->flush();
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_GT((*sink)->stats().odometry, 0u);
}

TEST(MavlinkSink, BadAddressIsNamed) {
  MavlinkSinkConfig c;
  c.udp.dest_ip = "10.0.0.300";
  auto sink = MavlinkSink::create(c);
  ASSERT_FALSE(sink);
  EXPECT_NE(sink.status().message().find("10.0.0.300"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::output
