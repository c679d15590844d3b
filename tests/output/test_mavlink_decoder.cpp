// Cross-checks flyvo's MAVLink frames with an independent decoder (node-mavlink, generated from
// the official XML) over real UDP on 127.0.0.1: HEARTBEAT, ODOMETRY and VISION_POSITION_ESTIMATE
// for a known trajectory, plus one corrupted frame that the decoder must reject by its CRC.
// Skipped, with the reason, when Node.js or the npm package is not installed.

#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "flyvo/output/mavlink.h"
#include "flyvo/output/udp_sender.h"
#include "hang_guard.h"
#include "mavlink_decoder_client.h"

namespace flyvo::output::mavlink {
namespace {

using testsupport::DecoderProcess;
using testsupport::JsonObject;
using testsupport::JsonReader;
using testsupport::JsonValue;
using testsupport::num;
using testsupport::str;

// ---- what was sent --------------------------------------------------------------------------

struct Sent {
  std::uint32_t msgid = 0;
  std::uint8_t seq = 0;
  bool corrupted = false;
  Heartbeat heartbeat;
  Odometry odometry;
  VisionPositionEstimate vision;
  SE3 truth_T_ned_b;
};

// Known trajectory: a climbing, yawing circle over the origin, flown with a downward camera.
SE3 truthBodyPoseNed(int k) {
  const double t = k / 70.0;
  const double yaw = 0.8 * t - 1.0;
  const double pitch = 0.1 * std::sin(2.0 * t);
  const double roll = -0.08 * std::cos(3.0 * t);
  const Eigen::Matrix3d R =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Vector3d p(5.0 * std::cos(0.5 * t), 5.0 * std::sin(0.5 * t), -2.0 - 0.3 * t);
  return SE3(R, p);
}

FrameConvention downwardCameraInEnuWorld() {
  FrameConvention conv;
  Eigen::Matrix3d R_b_c;
  R_b_c.col(0) = Eigen::Vector3d(0, 1, 0);
  R_b_c.col(1) = Eigen::Vector3d(-1, 0, 0);
  R_b_c.col(2) = Eigen::Vector3d(0, 0, 1);
  conv.T_frd_cam = SE3(R_b_c, Eigen::Vector3d(0.08, -0.02, 0.04));
  conv.R_ned_w = rotationNedFromEnu();
  return conv;
}

// JSON number (or null for NaN) -> the float that was on the wire.
void expectFloat(const JsonObject& o, const std::string& key, float sent, int index) {
  auto it = o.find(key);
  ASSERT_NE(it, o.end()) << "datagram " << index << ": no field " << key;
  if (std::isnan(sent)) {
    EXPECT_EQ(it->second.kind, JsonValue::Kind::kNull) << "datagram " << index << " " << key;
    return;
  }
  ASSERT_EQ(it->second.kind, JsonValue::Kind::kNumber) << "datagram " << index << " " << key;
  EXPECT_EQ(static_cast<float>(it->second.number), sent) << "datagram " << index << " " << key;
}

template <std::size_t N>
void expectFloats(const JsonObject& o, const std::string& key, const std::array<float, N>& sent, int index) {
  auto it = o.find(key);
  ASSERT_NE(it, o.end()) << "datagram " << index << ": no field " << key;
  ASSERT_EQ(it->second.kind, JsonValue::Kind::kArray);
  ASSERT_EQ(it->second.items.size(), N) << key;
  for (std::size_t i = 0; i < N; ++i) {
    const JsonValue& v = it->second.items[i];
    if (std::isnan(sent[i])) {
      EXPECT_EQ(v.kind, JsonValue::Kind::kNull) << "datagram " << index << " " << key << "[" << i << "]";
    } else {
      ASSERT_EQ(v.kind, JsonValue::Kind::kNumber);
      EXPECT_EQ(static_cast<float>(v.number), sent[i]) << "datagram " << index << " " << key << "[" << i << "]";
    }
  }
}

TEST(MavlinkDecoder, IndependentDecoderAgreesOnTrajectoryStream) {
  std::string why_not;
  const auto node = testsupport::findDecoder(&why_not);
  if (!node) GTEST_SKIP() << why_not;

  // Build the stream first so the decoder knows how many datagrams to expect.
  const FrameConvention conv = downwardCameraInEnuWorld();
  const SE3 T_w_ned(conv.R_ned_w.transpose(), Eigen::Vector3d::Zero());
  Encoder enc(1, kMavCompIdVisualInertialOdometry);
  std::vector<Sent> sent;
  std::vector<std::vector<std::uint8_t>> datagrams;
  std::array<std::uint8_t, kMaxFrameLen> buf{};
  auto push = [&](Sent s, std::size_t n) {
    datagrams.emplace_back(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
    sent.push_back(s);
  };
  constexpr int kPoses = 60;
  constexpr int kCorruptAt = 31;
  const std::int64_t t0_ns = 1'700'000'000'123'456'789;  // a boot-time-like large stamp
  for (int k = 0; k < kPoses; ++k) {
    if (k % 10 == 0) {
      Sent s;
      s.msgid = kHeartbeatInfo.id;
      s.seq = enc.nextSequence();
      s.heartbeat.custom_mode = static_cast<std::uint32_t>(k);
      auto n = enc.encode(s.heartbeat, buf);
      ASSERT_TRUE(n);
      push(s, *n);
    }
    const SE3 truth = truthBodyPoseNed(k);
    const SE3 T_w_c = T_w_ned * truth * conv.T_frd_cam;  // what the VO front end would report
    const SE3 T_ned_b = bodyPoseNed(T_w_c, conv);
    const std::int64_t t_ns = t0_ns + k * 14'285'714LL;
    Sent s;
    s.msgid = kOdometryInfo.id;
    s.seq = enc.nextSequence();
    s.truth_T_ned_b = truth;
    s.odometry = makeOdometry(t_ns, T_ned_b, static_cast<std::uint8_t>(k / 20), static_cast<std::int8_t>(50 + k % 50));
    s.odometry.vx = static_cast<float>(0.01 * k);  // a known velocity for a few fields
    auto n = enc.encode(s.odometry, buf);
    ASSERT_TRUE(n);
    if (k == kCorruptAt) {
      buf[kHeaderLen + 9] ^= 0x10;  // inside x: only the CRC can tell
      s.corrupted = true;
    }
    push(s, *n);
    if (k % 6 == 0) {
      Sent v;
      v.msgid = kVisionPositionEstimateInfo.id;
      v.seq = enc.nextSequence();
      v.truth_T_ned_b = truth;
      v.vision = makeVisionPositionEstimate(t_ns, T_ned_b, 0);
      auto m = enc.encode(v.vision, buf);
      ASSERT_TRUE(m);
      push(v, *m);
    }
  }

  DecoderProcess decoder;
  const int expect = static_cast<int>(datagrams.size());
  ASSERT_TRUE(
      decoder.start(*node, testsupport::decoderScript(), expect, testsupport::hangGuard(std::chrono::seconds(20))))
      << "could not start " << *node;
  const auto deadline = std::chrono::steady_clock::now() + testsupport::hangGuard(std::chrono::seconds(30));

  const int port = testsupport::waitForDecoderPort(decoder, deadline);
  ASSERT_GT(port, 0) << "decoder did not report its port";

  auto sender = UdpSender::open({"127.0.0.1", static_cast<std::uint16_t>(port), "127.0.0.1", 0});
  ASSERT_TRUE(sender) << sender.status().toString();
  for (const auto& d : datagrams) {
    ASSERT_TRUE(sender->send(std::span<const std::uint8_t>(d.data(), d.size()))) << sender->lastError().toString();
    ::usleep(200);  // pace like a 5 kHz link; loopback would take it all at once anyway
  }

  std::map<int, JsonObject> decoded;
  std::optional<JsonObject> summary;
  while (!summary) {
    auto line = decoder.readLine(deadline);
    ASSERT_TRUE(line) << "decoder output ended before its summary";
    JsonReader r(*line);
    auto o = r.object();
    if (!o) continue;  // not one of ours (a library log line)
    if (o->count("summary")) {
      summary = std::move(o);
    } else if (o->count("i")) {
      decoded[static_cast<int>(num(*o, "i"))] = std::move(*o);
    }
  }
  EXPECT_EQ(decoder.wait(deadline), 0) << "decoder exit status";

  EXPECT_EQ(static_cast<int>(num(*summary, "datagrams")), expect);
  EXPECT_EQ(static_cast<int>(num(*summary, "valid")), expect - 1);
  // The splitter counts every failed start-byte candidate: after rejecting the corrupt frame it
  // rescans that datagram's remaining bytes, so one bad datagram may count more than once. That
  // exactly one datagram was rejected, by its CRC, is checked line by line below.
  EXPECT_GE(static_cast<int>(num(*summary, "invalid")), 1);
  EXPECT_EQ(static_cast<int>(num(*summary, "unknown")), 0);
  ASSERT_EQ(static_cast<int>(decoded.size()), expect) << "one line per datagram";

  int odometry_checked = 0;
  for (int i = 0; i < expect; ++i) {
    const JsonObject& o = decoded[i];
    const Sent& s = sent[static_cast<std::size_t>(i)];
    if (s.corrupted) {
      EXPECT_EQ(str(o, "rejected"), "crc") << "datagram " << i << " had a flipped payload bit";
      continue;
    }
    ASSERT_EQ(o.count("rejected"), 0u) << "datagram " << i << " rejected: " << str(o, "rejected");
    EXPECT_EQ(static_cast<std::uint32_t>(num(o, "msgid")), s.msgid) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(num(o, "seq")), s.seq) << "datagram " << i;
    EXPECT_EQ(static_cast<int>(num(o, "sysid")), 1);
    EXPECT_EQ(static_cast<int>(num(o, "compid")), kMavCompIdVisualInertialOdometry);
    if (s.msgid == kHeartbeatInfo.id) {
      EXPECT_EQ(str(o, "name"), "HEARTBEAT");
      EXPECT_EQ(static_cast<std::uint32_t>(num(o, "custom_mode")), s.heartbeat.custom_mode);
      EXPECT_EQ(static_cast<int>(num(o, "type")), kMavTypeOnboardController);
      EXPECT_EQ(static_cast<int>(num(o, "autopilot")), kMavAutopilotInvalid);
      EXPECT_EQ(static_cast<int>(num(o, "system_status")), kMavStateActive);
      EXPECT_EQ(static_cast<int>(num(o, "mavlink_version")), 3);
    } else if (s.msgid == kOdometryInfo.id) {
      const Odometry& m = s.odometry;
      EXPECT_EQ(str(o, "name"), "ODOMETRY");
      EXPECT_EQ(str(o, "time_usec"), std::to_string(m.time_usec)) << "datagram " << i;
      expectFloat(o, "x", m.x, i);
      expectFloat(o, "y", m.y, i);
      expectFloat(o, "z", m.z, i);
      expectFloats(o, "q", m.q, i);
      expectFloat(o, "vx", m.vx, i);
      expectFloat(o, "vy", m.vy, i);
      expectFloat(o, "yawspeed", m.yawspeed, i);
      expectFloats(o, "pose_covariance", m.pose_covariance, i);
      expectFloats(o, "velocity_covariance", m.velocity_covariance, i);
      EXPECT_EQ(static_cast<int>(num(o, "frame_id")), kMavFrameLocalNed);
      EXPECT_EQ(static_cast<int>(num(o, "child_frame_id")), kMavFrameBodyFrd);
      EXPECT_EQ(static_cast<int>(num(o, "reset_counter")), m.reset_counter);
      EXPECT_EQ(static_cast<int>(num(o, "estimator_type")), kMavEstimatorTypeVision);
      EXPECT_EQ(static_cast<int>(num(o, "quality")), m.quality);
      // End to end: what the decoder read is the trajectory's body pose in NED.
      const Eigen::Vector3d p(num(o, "x"), num(o, "y"), num(o, "z"));
      EXPECT_LT((p - s.truth_T_ned_b.translation()).norm(), 1e-5) << "datagram " << i;
      const auto& q = o.at("q").items;
      const Eigen::Quaterniond qd(q[0].number, q[1].number, q[2].number, q[3].number);
      EXPECT_GT(std::abs(qd.dot(s.truth_T_ned_b.unitQuaternion())), 1.0 - 1e-6) << "datagram " << i;
      ++odometry_checked;
    } else {
      const VisionPositionEstimate& v = s.vision;
      EXPECT_EQ(str(o, "name"), "VISION_POSITION_ESTIMATE");
      EXPECT_EQ(str(o, "usec"), std::to_string(v.usec));
      expectFloat(o, "x", v.x, i);
      expectFloat(o, "roll", v.roll, i);
      expectFloat(o, "pitch", v.pitch, i);
      expectFloat(o, "yaw", v.yaw, i);
      expectFloats(o, "covariance", v.covariance, i);
      const Eigen::Vector3d rpy = eulerZyx(s.truth_T_ned_b.rotationMatrix());
      EXPECT_NEAR(num(o, "yaw"), rpy.z(), 1e-6);
    }
  }
  EXPECT_EQ(odometry_checked, kPoses - 1);
}

}  // namespace
}  // namespace flyvo::output::mavlink
