// The MAVLink sink's UDP stream through the independent decoder (node-mavlink) on loopback,
// checked against the TUM log the TUM sink wrote from the same poses: CRCs, message ids,
// sequence, and every ODOMETRY's pose, body velocity and reset_counter.
// Skipped, with the reason, when Node.js or the npm package is not installed.

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>

#include "flyvo/io/trajectory_io.h"
#include "flyvo/output/pose_sinks.h"
#include "hang_guard.h"
#include "mavlink_decoder_client.h"
#include "pose_stream.h"
#include "temp_dir.h"

namespace flyvo::output {
namespace {

namespace fs = std::filesystem;
using testsupport::JsonObject;
using testsupport::JsonReader;
using testsupport::num;
using testsupport::str;

std::int64_t g_now_ns = 0;
std::int64_t testClock() { return g_now_ns; }

MavlinkSinkConfig sinkConfig(std::uint16_t port) {
  MavlinkSinkConfig c;
  c.udp = {"127.0.0.1", port, "127.0.0.1", 0};
  c.system_id = 3;
  c.vision_position_estimate = true;
  c.clock = &testClock;
  Eigen::Matrix3d R_b_c;
  R_b_c << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  c.convention.T_frd_cam = SE3(R_b_c, Eigen::Vector3d(0.03, 0.0, 0.05));
  c.convention.R_ned_w = R_b_c;
  return c;
}

TEST(PoseSinksDecoder, MavlinkStreamMatchesTumLog) {
  std::string why_not;
  const auto node = testsupport::findDecoder(&why_not);
  if (!node) GTEST_SKIP() << why_not;

  testsupport::PoseStreamOptions o;
  o.lost_from = 90;
  o.lost_to = 100;
  o.reset_at = 150;
  const auto poses = testsupport::makePoseStream(o);

  // The heartbeat clock is the test's, so a dry run to the discard port tells how many
  // datagrams the decoder must wait for.
  std::uint64_t expect = 0;
  {
    auto dry = MavlinkSink::create(sinkConfig(9));
    ASSERT_TRUE(dry) << dry.status().toString();
    for (const auto& p : poses) {
      g_now_ns = p.t_pose_ns;
      (*dry)->onPose(p);
    }
    const MavlinkSinkStats& s = (*dry)->stats();
    expect = s.heartbeats + s.odometry + s.vision_position;
  }

  testsupport::DecoderProcess decoder;
  ASSERT_TRUE(decoder.start(*node, testsupport::decoderScript(), static_cast<int>(expect),
                            testsupport::hangGuard(std::chrono::seconds(20))));
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(30));
  const int port = testsupport::waitForDecoderPort(decoder, deadline);
  ASSERT_GT(port, 0) << "decoder did not report its port";

  const fs::path dir = testsupport::scratchDir();
  const std::string tum_path = (dir / "trajectory.tum").string();
  auto tum = TumLogSink::open(tum_path);
  ASSERT_TRUE(tum) << tum.status().toString();
  const MavlinkSinkConfig config = sinkConfig(static_cast<std::uint16_t>(port));
  auto mav = MavlinkSink::create(config);
  ASSERT_TRUE(mav) << mav.status().toString();
  std::map<int, JsonObject> decoded;
  std::optional<JsonObject> summary;
  // Reads decoder lines until `count` datagrams are decoded (or the summary arrives).
  auto readUntil = [&](std::size_t count) {
    while (decoded.size() < count && !summary) {
      auto line = decoder.readLine(deadline);
      if (!line) return false;
      JsonReader r(*line);
      auto obj = r.object();
      if (!obj) continue;
      if (obj->count("summary")) {
        summary = std::move(obj);
      } else if (obj->count("i")) {
        decoded[static_cast<int>(num(*obj, "i"))] = std::move(*obj);
      }
    }
    return true;
  };
  for (const auto& p : poses) {
    g_now_ns = p.t_pose_ns;
    (*tum)->onPose(p);
    (*mav)->onPose(p);
    // Lock step with the decoder: a loaded machine must not overflow its socket buffer.
    const MavlinkSinkStats& s = (*mav)->stats();
    ASSERT_TRUE(readUntil(s.heartbeats + s.odometry + s.vision_position)) << "decoder stopped answering";
  }
  (*tum)->flush();
  EXPECT_EQ((*mav)->stats().send_failures, 0u);
  ASSERT_TRUE(readUntil(expect + 1));
  ASSERT_TRUE(summary) << "decoder output ended before its summary";
  EXPECT_EQ(decoder.wait(deadline), 0);
  EXPECT_EQ(static_cast<std::uint64_t>(num(*summary, "datagrams")), expect);
  EXPECT_EQ(static_cast<std::uint64_t>(num(*summary, "valid")), expect);  // every CRC good
  EXPECT_EQ(static_cast<int>(num(*summary, "invalid")), 0);

  auto traj = io::readTum(tum_path);
  ASSERT_TRUE(traj) << traj.status().toString();
  ASSERT_EQ(traj->size(), poses.size() - 10);
  std::map<std::uint64_t, std::size_t> tum_by_usec;
  for (std::size_t i = 0; i < traj->size(); ++i) {
    tum_by_usec[static_cast<std::uint64_t>((*traj)[i].t_ns / 1000)] = i;
  }

  int heartbeats = 0, odometry = 0, vision = 0, with_velocity = 0;
  for (int i = 0; i < static_cast<int>(expect); ++i) {
    const JsonObject& d = decoded[i];
    ASSERT_EQ(d.count("rejected"), 0u) << "datagram " << i << " rejected: " << str(d, "rejected");
    EXPECT_EQ(static_cast<int>(num(d, "seq")), i % 256);
    EXPECT_EQ(static_cast<int>(num(d, "sysid")), 3);
    EXPECT_EQ(static_cast<int>(num(d, "compid")), mavlink::kMavCompIdVisualInertialOdometry);
    const int msgid = static_cast<int>(num(d, "msgid"));
    if (msgid == 0) {
      EXPECT_EQ(str(d, "name"), "HEARTBEAT");
      EXPECT_EQ(static_cast<int>(num(d, "type")), mavlink::kMavTypeOnboardController);
      ++heartbeats;
      continue;
    }
    const std::string usec_key = msgid == 331 ? "time_usec" : "usec";
    const std::uint64_t usec = std::stoull(str(d, usec_key));
    const auto it = tum_by_usec.find(usec);
    ASSERT_NE(it, tum_by_usec.end()) << "datagram " << i << ": no TUM line at " << usec << " us";
    const std::size_t k = it->second;
    const SE3 T_ned_b = mavlink::bodyPoseNed((*traj)[k].T_w_c, config.convention);
    const Eigen::Vector3d p(num(d, "x"), num(d, "y"), num(d, "z"));
    EXPECT_LT((p - T_ned_b.translation()).norm(), 1e-5) << "datagram " << i;
    if (msgid == 102) {
      EXPECT_EQ(str(d, "name"), "VISION_POSITION_ESTIMATE");
      const Eigen::Vector3d rpy = mavlink::eulerZyx(T_ned_b.rotationMatrix());
      EXPECT_NEAR(num(d, "roll"), rpy.x(), 1e-6);
      EXPECT_NEAR(num(d, "pitch"), rpy.y(), 1e-6);
      EXPECT_NEAR(num(d, "yaw"), rpy.z(), 1e-6);
      ++vision;
      continue;
    }
    ASSERT_EQ(msgid, 331);
    EXPECT_EQ(str(d, "name"), "ODOMETRY");
    ++odometry;
    const auto& q = d.at("q").items;
    ASSERT_EQ(q.size(), 4u);
    const Eigen::Quaterniond qd(q[0].number, q[1].number, q[2].number, q[3].number);
    EXPECT_GT(std::abs(qd.dot(T_ned_b.unitQuaternion())), 1.0 - 1e-6) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(num(d, "frame_id")), mavlink::kMavFrameLocalNed);
    EXPECT_EQ(static_cast<int>(num(d, "child_frame_id")), mavlink::kMavFrameBodyFrd);
    const std::int64_t t_ns = (*traj)[k].t_ns;
    const int expect_reset = t_ns >= poses[150].t_ns ? 1 : 0;
    EXPECT_EQ(static_cast<int>(num(d, "reset_counter")), expect_reset) << "datagram " << i;
    const int quality = static_cast<int>(num(d, "quality"));
    EXPECT_GE(quality, 1);
    EXPECT_LE(quality, 100);
    // Velocity: from the previous TUM line, when it is the previous frame of the same world.
    const bool have_prev =
        k > 0 && t_ns - (*traj)[k - 1].t_ns <= testsupport::kStreamDtNs + 1 && !(t_ns == poses[150].t_ns);
    if (!have_prev) {
      EXPECT_EQ(d.at("vx").kind, testsupport::JsonValue::Kind::kNull) << "datagram " << i;
      continue;
    }
    const SE3 T_prev = mavlink::bodyPoseNed((*traj)[k - 1].T_w_c, config.convention);
    const double dt = static_cast<double>(t_ns - (*traj)[k - 1].t_ns) * 1e-9;
    const Eigen::Vector3d v_b =
        T_ned_b.rotationMatrix().transpose() * (T_ned_b.translation() - T_prev.translation()) / dt;
    const Eigen::Vector3d v(num(d, "vx"), num(d, "vy"), num(d, "vz"));
    EXPECT_LT((v - v_b).norm(), 1e-4 * std::max(1.0, v_b.norm())) << "datagram " << i;
    ++with_velocity;
  }
  const int valid = static_cast<int>(poses.size()) - 10;
  EXPECT_EQ(odometry, valid);
  EXPECT_EQ(vision, valid);
  EXPECT_EQ(heartbeats, 3);
  // Only the first pose, the first after the lost stretch and the first after the reset lack it.
  EXPECT_EQ(with_velocity, valid - 3);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace flyvo::output
