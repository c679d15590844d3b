#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/output/mavlink.h"
#include "flyvo/output/udp_sender.h"

namespace flyvo::output::mavlink {
namespace {

// ---- CRC_EXTRA, recomputed the way the MAVLink generator defines it -------------------------
// CRC over "NAME ", then for each base (non-extension) field in wire order "type name " and,
// for arrays, one byte with the array length; CRC_EXTRA = low byte XOR high byte.

struct FieldDef {
  const char* type;  // base type as in the XML, without the array suffix
  const char* name;
  std::uint8_t array_len;  // 0: scalar
};

std::uint8_t crcExtra(const char* msg_name, const std::vector<FieldDef>& wire_order_base_fields) {
  std::uint16_t crc = 0xFFFF;
  auto add = [&](const char* s) {
    for (const char* c = s; *c != '\0'; ++c) crc = crcAccumulate(static_cast<std::uint8_t>(*c), crc);
    crc = crcAccumulate(' ', crc);
  };
  add(msg_name);
  for (const FieldDef& f : wire_order_base_fields) {
    add(f.type);
    add(f.name);
    if (f.array_len != 0) crc = crcAccumulate(f.array_len, crc);
  }
  return static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
}

TEST(Mavlink, CrcMatchesMcrf4xxCheckValue) {
  const char* check = "123456789";
  const std::uint16_t crc = crcX25(std::span(reinterpret_cast<const std::uint8_t*>(check), std::strlen(check)));
  EXPECT_EQ(crc, 0x6F91) << "CRC-16/MCRF4XX check value";
}

TEST(Mavlink, CrcExtraMatchesFieldDefinitions) {
  // Field lists transcribed from minimal.xml/common.xml in wire order (size-sorted).
  EXPECT_EQ(crcExtra("HEARTBEAT", {{"uint32_t", "custom_mode", 0},
                                   {"uint8_t", "type", 0},
                                   {"uint8_t", "autopilot", 0},
                                   {"uint8_t", "base_mode", 0},
                                   {"uint8_t", "system_status", 0},
                                   {"uint8_t", "mavlink_version", 0}}),
            kHeartbeatInfo.crc_extra);
  EXPECT_EQ(crcExtra("VISION_POSITION_ESTIMATE", {{"uint64_t", "usec", 0},
                                                  {"float", "x", 0},
                                                  {"float", "y", 0},
                                                  {"float", "z", 0},
                                                  {"float", "roll", 0},
                                                  {"float", "pitch", 0},
                                                  {"float", "yaw", 0}}),
            kVisionPositionEstimateInfo.crc_extra);
  EXPECT_EQ(crcExtra("ODOMETRY", {{"uint64_t", "time_usec", 0},
                                  {"float", "x", 0},
                                  {"float", "y", 0},
                                  {"float", "z", 0},
                                  {"float", "q", 4},
                                  {"float", "vx", 0},
                                  {"float", "vy", 0},
                                  {"float", "vz", 0},
                                  {"float", "rollspeed", 0},
                                  {"float", "pitchspeed", 0},
                                  {"float", "yawspeed", 0},
                                  {"float", "pose_covariance", 21},
                                  {"float", "velocity_covariance", 21},
                                  {"uint8_t", "frame_id", 0},
                                  {"uint8_t", "child_frame_id", 0}}),
            kOdometryInfo.crc_extra);
  // The published values (common.xml generated headers).
  EXPECT_EQ(kHeartbeatInfo.crc_extra, 50);
  EXPECT_EQ(kVisionPositionEstimateInfo.crc_extra, 158);
  EXPECT_EQ(kOdometryInfo.crc_extra, 91);
}

TEST(Mavlink, PayloadLengthsMatchDefinitions) {
  std::array<std::uint8_t, kMaxPayloadLen> buf{};
  EXPECT_EQ(packPayload(Heartbeat{}, buf.data()), 9u);
  EXPECT_EQ(packPayload(VisionPositionEstimate{}, buf.data()), 117u);
  EXPECT_EQ(packPayload(Odometry{}, buf.data()), 233u);
  // min_len: sum of base field sizes.
  EXPECT_EQ(kHeartbeatInfo.min_len, 4 + 5);
  EXPECT_EQ(kVisionPositionEstimateInfo.min_len, 8 + 6 * 4);
  EXPECT_EQ(kOdometryInfo.min_len, 8 + 3 * 4 + 16 + 6 * 4 + 2 * 84 + 2);
}

TEST(Mavlink, HeartbeatFrameBytes) {
  Encoder enc(42, kMavCompIdVisualInertialOdometry);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  Heartbeat hb;
  hb.custom_mode = 0x01020304;
  auto n = enc.encode(hb, out);
  ASSERT_TRUE(n) << n.status().toString();
  ASSERT_EQ(*n, kHeaderLen + 9 + kChecksumLen);
  const std::uint8_t header[] = {0xFD, 9, 0, 0, 0, 42, 197, 0, 0, 0};
  for (std::size_t i = 0; i < sizeof header; ++i) EXPECT_EQ(out[i], header[i]) << "header byte " << i;
  const std::uint8_t payload[] = {
      0x04, 0x03, 0x02, 0x01, kMavTypeOnboardController, kMavAutopilotInvalid, 0, kMavStateActive, 3};
  for (std::size_t i = 0; i < sizeof payload; ++i) {
    EXPECT_EQ(out[kHeaderLen + i], payload[i]) << "payload byte " << i;
  }
  // The CRC, computed here byte by byte from its definition rather than through crcX25.
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 1; i < kHeaderLen + 9; ++i) {
    std::uint16_t x = static_cast<std::uint16_t>(crc ^ out[i]);
    for (int b = 0; b < 8; ++b)
      x = (x & 1) ? static_cast<std::uint16_t>((x >> 1) ^ 0x8408) : static_cast<std::uint16_t>(x >> 1);
    crc = x;
  }
  {
    std::uint16_t x = static_cast<std::uint16_t>(crc ^ 50);
    for (int b = 0; b < 8; ++b)
      x = (x & 1) ? static_cast<std::uint16_t>((x >> 1) ^ 0x8408) : static_cast<std::uint16_t>(x >> 1);
    crc = x;
  }
  EXPECT_EQ(out[kHeaderLen + 9], crc & 0xFF);
  EXPECT_EQ(out[kHeaderLen + 10], crc >> 8);
  EXPECT_EQ(enc.nextSequence(), 1);
}

TEST(Mavlink, OdometryFieldOffsetsAndTruncation) {
  Odometry m;
  m.time_usec = 0x1122334455667788ull;
  m.x = 1.5f;
  m.q = {0.5f, -0.5f, 0.25f, 2.0f};
  m.vz = -3.0f;
  m.yawspeed = 7.0f;
  m.pose_covariance[0] = 11.0f;
  m.velocity_covariance[20] = 13.0f;
  m.frame_id = kMavFrameLocalNed;
  m.child_frame_id = kMavFrameBodyFrd;
  m.reset_counter = 5;
  m.estimator_type = kMavEstimatorTypeVision;
  m.quality = 0;  // trailing zero: truncated away
  std::array<std::uint8_t, kMaxFrameLen> out{};
  Encoder enc(1, 197);
  auto n = enc.encode(m, out);
  ASSERT_TRUE(n);
  EXPECT_EQ(out[1], 232) << "quality == 0 is the only trailing zero";
  EXPECT_EQ(*n, kHeaderLen + 232 + kChecksumLen);
  EXPECT_EQ(out[7] | (out[8] << 8) | (out[9] << 16), 331);
  const std::uint8_t* p = out.data() + kHeaderLen;
  auto f32 = [&](std::size_t off) {
    float v;
    std::memcpy(&v, p + off, 4);  // the test host is little-endian, like the wire
    return v;
  };
  std::uint64_t t;
  std::memcpy(&t, p, 8);
  EXPECT_EQ(t, m.time_usec);
  EXPECT_EQ(f32(8), 1.5f);
  EXPECT_EQ(f32(20), 0.5f);
  EXPECT_EQ(f32(24), -0.5f);
  EXPECT_EQ(f32(32), 2.0f);
  EXPECT_EQ(f32(44), -3.0f);
  EXPECT_EQ(f32(56), 7.0f);
  EXPECT_EQ(f32(60), 11.0f);
  EXPECT_EQ(f32(144 + 80), 13.0f);
  EXPECT_EQ(p[228], kMavFrameLocalNed);
  EXPECT_EQ(p[229], kMavFrameBodyFrd);
  EXPECT_EQ(p[230], 5);
  EXPECT_EQ(p[231], kMavEstimatorTypeVision);

  m.quality = -1;  // int8 on the wire
  ASSERT_TRUE(enc.encode(m, out));
  EXPECT_EQ(out[1], 233);
  EXPECT_EQ(out[kHeaderLen + 232], 0xFF);
}

TEST(Mavlink, AllZeroPayloadKeepsOneByteAndRoundTrips) {
  Heartbeat zero{0, 0, 0, 0, 0, 0};
  std::array<std::uint8_t, kMaxFrameLen> out{};
  Encoder enc(1, 1);
  auto n = enc.encode(zero, out);
  ASSERT_TRUE(n);
  EXPECT_EQ(out[1], 1);
  auto frame = parseFrame(std::span<const std::uint8_t>(out.data(), *n));
  ASSERT_TRUE(frame) << frame.status().toString();
  Heartbeat back{1, 1, 1, 1, 1, 1};
  ASSERT_TRUE(unpack(*frame, back));
  EXPECT_EQ(back.custom_mode, 0u);
  EXPECT_EQ(back.mavlink_version, 0);
}

TEST(Mavlink, RoundTripAllMessages) {
  Encoder enc(7, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};

  Odometry odo =
      makeOdometry(1'234'567'891'000, SE3(Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2), Eigen::Vector3d(1, -2, 3)), 4, 87);
  auto n = enc.encode(odo, out);
  ASSERT_TRUE(n);
  auto f = parseFrame(std::span<const std::uint8_t>(out.data(), *n));
  ASSERT_TRUE(f) << f.status().toString();
  EXPECT_EQ(f->frame_len, *n);
  EXPECT_EQ(f->system_id, 7);
  EXPECT_EQ(f->component_id, 197);
  EXPECT_EQ(f->sequence, 0);
  Odometry o2;
  ASSERT_TRUE(unpack(*f, o2));
  EXPECT_EQ(o2.time_usec, 1'234'567'891u);
  EXPECT_EQ(o2.x, odo.x);
  EXPECT_EQ(o2.z, odo.z);
  EXPECT_EQ(o2.q, odo.q);
  EXPECT_TRUE(std::isnan(o2.vx));
  EXPECT_TRUE(std::isnan(o2.pose_covariance[0]));
  EXPECT_EQ(o2.pose_covariance[1], 0.0f);
  EXPECT_EQ(o2.reset_counter, 4);
  EXPECT_EQ(o2.quality, 87);
  EXPECT_EQ(o2.estimator_type, kMavEstimatorTypeVision);
  Heartbeat wrong;
  EXPECT_FALSE(unpack(*f, wrong));

  VisionPositionEstimate vpe = makeVisionPositionEstimate(5'000'000, SE3(), 2);
  vpe.yaw = 1.25f;
  n = enc.encode(vpe, out);
  ASSERT_TRUE(n);
  f = parseFrame(std::span<const std::uint8_t>(out.data(), *n));
  ASSERT_TRUE(f) << f.status().toString();
  EXPECT_EQ(f->sequence, 1);
  VisionPositionEstimate v2;
  ASSERT_TRUE(unpack(*f, v2));
  EXPECT_EQ(v2.usec, 5000u);
  EXPECT_EQ(v2.yaw, 1.25f);
  EXPECT_EQ(v2.reset_counter, 2);
  EXPECT_TRUE(std::isnan(v2.covariance[0]));
}

TEST(Mavlink, ParserRejectsEveryCorruptedByte) {
  Encoder enc(1, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  auto n = enc.encode(makeOdometry(10'000, SE3(), 0, 50), out);
  ASSERT_TRUE(n);
  // Every single-bit flip after STX must be caught (by the CRC, or by a length/id check).
  int accepted = 0;
  for (std::size_t i = 1; i < *n; ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      auto copy = out;
      copy[i] ^= static_cast<std::uint8_t>(1u << bit);
      if (parseFrame(std::span<const std::uint8_t>(copy.data(), kMaxFrameLen))) ++accepted;
    }
  }
  EXPECT_EQ(accepted, 0);

  auto copy = out;
  copy[kHeaderLen + 3] ^= 0x40;
  auto bad = parseFrame(std::span<const std::uint8_t>(copy.data(), *n));
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.status().code(), Errc::kCorrupt);
  EXPECT_NE(bad.status().message().find("ODOMETRY"), std::string::npos) << bad.status().message();
  EXPECT_NE(bad.status().message().find("CRC"), std::string::npos);
}

TEST(Mavlink, ParserNamesWhatIsWrong) {
  Encoder enc(1, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  auto n = enc.encode(Heartbeat{}, out);
  ASSERT_TRUE(n);

  auto v1 = out;
  v1[0] = 0xFE;
  auto r = parseFrame(std::span<const std::uint8_t>(v1.data(), *n));
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("0xFE"), std::string::npos) << r.status().message();

  r = parseFrame(std::span<const std::uint8_t>(out.data(), *n - 1));
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("truncated"), std::string::npos) << r.status().message();

  auto unknown = out;
  unknown[7] = 0x39;  // msgid 57
  r = parseFrame(std::span<const std::uint8_t>(unknown.data(), *n));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.status().code(), Errc::kUnsupported);
  EXPECT_NE(r.status().message().find("57"), std::string::npos) << r.status().message();

  auto too_long = out;
  too_long[1] = 10;  // HEARTBEAT has at most 9 payload bytes
  r = parseFrame(std::span<const std::uint8_t>(too_long.data(), kMaxFrameLen));
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("payload length 10"), std::string::npos) << r.status().message();
}

TEST(Mavlink, SequenceWrapsAndSmallBufferIsRefused) {
  Encoder enc(1, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  for (int i = 0; i < 255; ++i) ASSERT_TRUE(enc.encode(Heartbeat{}, out));
  EXPECT_EQ(enc.nextSequence(), 255);
  ASSERT_TRUE(enc.encode(Heartbeat{}, out));
  EXPECT_EQ(out[4], 255);
  EXPECT_EQ(enc.nextSequence(), 0);

  std::array<std::uint8_t, 100> small{};
  auto r = enc.encode(Odometry{}, small);
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("ODOMETRY"), std::string::npos);
  EXPECT_NE(r.status().message().find("245"), std::string::npos) << r.status().message();
  EXPECT_EQ(enc.nextSequence(), 0) << "a refused encode must not use up a sequence number";
}

TEST(Mavlink, EncodingAndSendingDoNotAllocate) {
  Encoder enc(1, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  auto sender = UdpSender::open({"127.0.0.1", 9, "127.0.0.1", 0});  // discard port; nobody reads
  ASSERT_TRUE(sender) << sender.status().toString();
  const SE3 T_ned_b(Eigen::Quaterniond(1, 0, 0, 0), Eigen::Vector3d(1, 2, 3));
  testsupport::AllocWatch watch;
  std::size_t bytes = 0;
  for (int i = 0; i < 1000; ++i) {
    const Odometry m = makeOdometry(i * 14'285'714LL, T_ned_b, 0, 100);
    auto n = enc.encode(m, out);
    if (!n) continue;
    bytes += *n;
    (void)sender->send(std::span<const std::uint8_t>(out.data(), *n));
    auto frame = parseFrame(std::span<const std::uint8_t>(out.data(), *n));
    if (!frame) ADD_FAILURE() << frame.status().toString();
  }
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_GT(bytes, 1000u * 200u);
}

// ---- frame conventions -------------------------------------------------------------------

// Downward camera, image top towards the nose: image x = body right, image y = body back,
// optical axis = body down.
SE3 downwardCamera() {
  Eigen::Matrix3d R_b_c;
  R_b_c.col(0) = Eigen::Vector3d(0, 1, 0);
  R_b_c.col(1) = Eigen::Vector3d(-1, 0, 0);
  R_b_c.col(2) = Eigen::Vector3d(0, 0, 1);
  return SE3(R_b_c, Eigen::Vector3d(0.1, 0.0, 0.05));
}

TEST(FrameConvention, HoverFacingNorthInEnuWorld) {
  FrameConvention conv;
  conv.T_frd_cam = downwardCamera();
  conv.R_ned_w = rotationNedFromEnu();
  // Worked by hand: vehicle level, nose north, at ENU (east 1, north 2, up 3). The camera looks
  // down (world -z), image right is east (+x), image down is south (-y).
  Eigen::Matrix3d R_w_c;
  R_w_c.col(0) = Eigen::Vector3d(1, 0, 0);
  R_w_c.col(1) = Eigen::Vector3d(0, -1, 0);
  R_w_c.col(2) = Eigen::Vector3d(0, 0, -1);
  // Camera 0.1 m ahead of and 0.05 m below the body origin: north +0.1, up -0.05.
  const SE3 T_w_c(R_w_c, Eigen::Vector3d(1.0, 2.1, 2.95));
  const SE3 T_ned_b = bodyPoseNed(T_w_c, conv);
  EXPECT_LT((T_ned_b.translation() - Eigen::Vector3d(2, 1, -3)).norm(), 1e-12);
  EXPECT_LT((T_ned_b.rotationMatrix() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
}

TEST(FrameConvention, YawEastAndEulerAngles) {
  FrameConvention conv;
  conv.T_frd_cam = downwardCamera();
  conv.R_ned_w = rotationNedFromEnu();
  // Nose east: image right is south, image down (body back) is west.
  Eigen::Matrix3d R_w_c;
  R_w_c.col(0) = Eigen::Vector3d(0, -1, 0);
  R_w_c.col(1) = Eigen::Vector3d(-1, 0, 0);
  R_w_c.col(2) = Eigen::Vector3d(0, 0, -1);
  const SE3 T_ned_b = bodyPoseNed(SE3(R_w_c, Eigen::Vector3d(0, 0, 10)), conv);
  const Eigen::Vector3d rpy = eulerZyx(T_ned_b.rotationMatrix());
  EXPECT_NEAR(rpy.x(), 0.0, 1e-12);
  EXPECT_NEAR(rpy.y(), 0.0, 1e-12);
  EXPECT_NEAR(rpy.z(), M_PI / 2, 1e-12) << "nose east is yaw +90 deg in NED";
  const VisionPositionEstimate v = makeVisionPositionEstimate(0, T_ned_b, 0);
  EXPECT_NEAR(v.yaw, static_cast<float>(M_PI / 2), 1e-6f);
  EXPECT_NEAR(v.z, -10.05f, 1e-5f) << "the body sits 5 cm above the camera at 10 m up";
}

TEST(FrameConvention, EulerRoundTripsThroughPoses) {
  FrameConvention conv;
  conv.T_frd_cam = downwardCamera();
  conv.R_ned_w = rotationNedFromEnu();
  const SE3 T_w_ned(conv.R_ned_w.transpose(), Eigen::Vector3d::Zero());
  for (double yaw : {-2.5, -0.3, 0.0, 1.1, 3.0}) {
    for (double pitch : {-0.6, 0.0, 0.4}) {
      for (double roll : {-0.5, 0.2}) {
        const Eigen::Matrix3d R =
            (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
             Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                .toRotationMatrix();
        const SE3 T_ned_b(R, Eigen::Vector3d(3, -4, -5));
        const SE3 T_w_c = T_w_ned * T_ned_b * conv.T_frd_cam;
        const SE3 back = bodyPoseNed(T_w_c, conv);
        EXPECT_LT((back.translation() - T_ned_b.translation()).norm(), 1e-12);
        const Eigen::Vector3d rpy = eulerZyx(back.rotationMatrix());
        EXPECT_NEAR(rpy.x(), roll, 1e-9);
        EXPECT_NEAR(rpy.y(), pitch, 1e-9);
        EXPECT_NEAR(rpy.z(), yaw, 1e-9);
      }
    }
  }
}

// ---- UDP ---------------------------------------------------------------------------------

TEST(UdpSender, DeliversFramesOnLoopback) {
  const int rx = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(rx, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(rx, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  ASSERT_EQ(::getsockname(rx, reinterpret_cast<sockaddr*>(&addr), &len), 0);

  auto sender = UdpSender::open({"127.0.0.1", ntohs(addr.sin_port), "127.0.0.1", 0});
  ASSERT_TRUE(sender) << sender.status().toString();
  EXPECT_NE(sender->localPort(), 0);
  Encoder enc(3, 197);
  std::array<std::uint8_t, kMaxFrameLen> out{};
  auto n = enc.encode(Heartbeat{}, out);
  ASSERT_TRUE(n);
  ASSERT_TRUE(sender->send(std::span<const std::uint8_t>(out.data(), *n))) << sender->lastError().toString();
  EXPECT_EQ(sender->sent(), 1u);

  pollfd pfd{rx, POLLIN, 0};
  ASSERT_EQ(::poll(&pfd, 1, 5000), 1) << "no datagram on loopback within 5 s";
  std::array<std::uint8_t, 512> buf{};
  sockaddr_in from{};
  socklen_t from_len = sizeof from;
  const ssize_t got = ::recvfrom(rx, buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &from_len);
  ::close(rx);
  ASSERT_EQ(got, static_cast<ssize_t>(*n));
  EXPECT_EQ(ntohs(from.sin_port), sender->localPort()) << "sent from the socket bound at start-up";
  auto f = parseFrame(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(got)));
  ASSERT_TRUE(f) << f.status().toString();
  EXPECT_EQ(f->system_id, 3);
}

TEST(UdpSender, BadAddressesAreNamed) {
  auto r = UdpSender::open({"300.1.2.3", 14540, "0.0.0.0", 0});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.status().code(), Errc::kInvalid);
  EXPECT_NE(r.status().message().find("300.1.2.3"), std::string::npos);
  r = UdpSender::open({"127.0.0.1", 14540, "localhost", 0});
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("bind_ip 'localhost'"), std::string::npos);
  r = UdpSender::open({"127.0.0.1", 0, "0.0.0.0", 0});
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("dest_port"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::output::mavlink
