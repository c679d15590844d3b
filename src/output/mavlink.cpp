#include "flyvo/output/mavlink.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>

namespace flyvo::output::mavlink {
namespace {

// Little-endian field access, independent of the host's byte order.
void putU8(std::uint8_t* p, std::size_t off, std::uint8_t v) noexcept { p[off] = v; }
void putU32(std::uint8_t* p, std::size_t off, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i)
    p[off + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}
void putU64(std::uint8_t* p, std::size_t off, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i)
    p[off + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}
void putF32(std::uint8_t* p, std::size_t off, float v) noexcept { putU32(p, off, std::bit_cast<std::uint32_t>(v)); }
template <std::size_t N>
void putF32s(std::uint8_t* p, std::size_t off, const std::array<float, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    putF32(p, off + 4 * i, v[i]);
}

std::uint32_t getU32(const std::uint8_t* p, std::size_t off) noexcept {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i)
    v = (v << 8) | p[off + static_cast<std::size_t>(i)];
  return v;
}
std::uint64_t getU64(const std::uint8_t* p, std::size_t off) noexcept {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i)
    v = (v << 8) | p[off + static_cast<std::size_t>(i)];
  return v;
}
float getF32(const std::uint8_t* p, std::size_t off) noexcept { return std::bit_cast<float>(getU32(p, off)); }
template <std::size_t N>
void getF32s(const std::uint8_t* p, std::size_t off, std::array<float, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    v[i] = getF32(p, off + 4 * i);
}

// Copies a possibly truncated payload into a zeroed, full-length buffer.
void restorePayload(const FrameView& frame, std::array<std::uint8_t, kMaxPayloadLen>& buf) noexcept {
  buf.fill(0);
  std::memcpy(buf.data(), frame.payload.data(), std::min(frame.payload.size(), buf.size()));
}

std::string hex2(unsigned v) {
  char s[8];
  std::snprintf(s, sizeof s, "0x%02X", v & 0xFFu);
  return s;
}
std::string hex4(unsigned v) {
  char s[8];
  std::snprintf(s, sizeof s, "0x%04X", v & 0xFFFFu);
  return s;
}

}  // namespace

const MessageInfo* findMessage(std::uint32_t msgid) noexcept {
  switch (msgid) {
    case kHeartbeatInfo.id:
      return &kHeartbeatInfo;
    case kVisionPositionEstimateInfo.id:
      return &kVisionPositionEstimateInfo;
    case kOdometryInfo.id:
      return &kOdometryInfo;
    default:
      return nullptr;
  }
}

std::uint16_t crcX25(std::span<const std::uint8_t> bytes, std::uint16_t crc) noexcept {
  for (std::uint8_t b : bytes)
    crc = crcAccumulate(b, crc);
  return crc;
}

// Offsets follow the wire order: fields sorted by type size, largest first, extensions last.
std::size_t packPayload(const Heartbeat& m, std::uint8_t* p) noexcept {
  putU32(p, 0, m.custom_mode);
  putU8(p, 4, m.type);
  putU8(p, 5, m.autopilot);
  putU8(p, 6, m.base_mode);
  putU8(p, 7, m.system_status);
  putU8(p, 8, m.mavlink_version);
  return kHeartbeatInfo.max_len;
}

std::size_t packPayload(const Odometry& m, std::uint8_t* p) noexcept {
  putU64(p, 0, m.time_usec);
  putF32(p, 8, m.x);
  putF32(p, 12, m.y);
  putF32(p, 16, m.z);
  putF32s(p, 20, m.q);
  putF32(p, 36, m.vx);
  putF32(p, 40, m.vy);
  putF32(p, 44, m.vz);
  putF32(p, 48, m.rollspeed);
  putF32(p, 52, m.pitchspeed);
  putF32(p, 56, m.yawspeed);
  putF32s(p, 60, m.pose_covariance);
  putF32s(p, 144, m.velocity_covariance);
  putU8(p, 228, m.frame_id);
  putU8(p, 229, m.child_frame_id);
  putU8(p, 230, m.reset_counter);
  putU8(p, 231, m.estimator_type);
  putU8(p, 232, static_cast<std::uint8_t>(m.quality));
  return kOdometryInfo.max_len;
}

std::size_t packPayload(const VisionPositionEstimate& m, std::uint8_t* p) noexcept {
  putU64(p, 0, m.usec);
  putF32(p, 8, m.x);
  putF32(p, 12, m.y);
  putF32(p, 16, m.z);
  putF32(p, 20, m.roll);
  putF32(p, 24, m.pitch);
  putF32(p, 28, m.yaw);
  putF32s(p, 32, m.covariance);
  putU8(p, 116, m.reset_counter);
  return kVisionPositionEstimateInfo.max_len;
}

template <typename Message>
Result<std::size_t> Encoder::encodeMessage(const MessageInfo& info, const Message& msg, std::span<std::uint8_t> out) {
  const std::size_t needed = kHeaderLen + info.max_len + kChecksumLen;
  if (out.size() < needed) {
    return Status(Errc::kInvalid, std::string("mavlink ") + info.name + ": output buffer of " +
                                      std::to_string(out.size()) + " bytes, need " + std::to_string(needed));
  }
  std::uint8_t* f = out.data();
  std::size_t len = packPayload(msg, f + kHeaderLen);
  // MAVLink 2 drops trailing zero bytes but always sends at least one payload byte.
  while (len > 1 && f[kHeaderLen + len - 1] == 0)
    --len;
  f[0] = kStxV2;
  f[1] = static_cast<std::uint8_t>(len);
  f[2] = 0;  // incompat flags: unsigned
  f[3] = 0;  // compat flags
  f[4] = sequence_;
  f[5] = system_id_;
  f[6] = component_id_;
  f[7] = static_cast<std::uint8_t>(info.id & 0xFF);
  f[8] = static_cast<std::uint8_t>((info.id >> 8) & 0xFF);
  f[9] = static_cast<std::uint8_t>((info.id >> 16) & 0xFF);
  std::uint16_t crc = crcX25(std::span<const std::uint8_t>(f + 1, kHeaderLen - 1 + len));
  crc = crcAccumulate(info.crc_extra, crc);
  f[kHeaderLen + len] = static_cast<std::uint8_t>(crc & 0xFF);
  f[kHeaderLen + len + 1] = static_cast<std::uint8_t>(crc >> 8);
  ++sequence_;
  return kHeaderLen + len + kChecksumLen;
}

Result<std::size_t> Encoder::encode(const Heartbeat& msg, std::span<std::uint8_t> out) {
  return encodeMessage(kHeartbeatInfo, msg, out);
}
Result<std::size_t> Encoder::encode(const Odometry& msg, std::span<std::uint8_t> out) {
  return encodeMessage(kOdometryInfo, msg, out);
}
Result<std::size_t> Encoder::encode(const VisionPositionEstimate& msg, std::span<std::uint8_t> out) {
  return encodeMessage(kVisionPositionEstimateInfo, msg, out);
}

Result<FrameView> parseFrame(std::span<const std::uint8_t> bytes) {
  if (bytes.empty()) return Status(Errc::kCorrupt, "mavlink: empty input");
  if (bytes[0] != kStxV2) {
    return Status(Errc::kCorrupt, "mavlink: byte 0 is " + hex2(bytes[0]) + ", not the v2 start marker 0xFD");
  }
  if (bytes.size() < kHeaderLen + kChecksumLen) {
    return Status(Errc::kCorrupt, "mavlink: truncated header (" + std::to_string(bytes.size()) + " bytes)");
  }
  FrameView v;
  const std::size_t len = bytes[1];
  v.incompat_flags = bytes[2];
  v.compat_flags = bytes[3];
  v.sequence = bytes[4];
  v.system_id = bytes[5];
  v.component_id = bytes[6];
  v.msgid = static_cast<std::uint32_t>(bytes[7]) | (static_cast<std::uint32_t>(bytes[8]) << 8) |
            (static_cast<std::uint32_t>(bytes[9]) << 16);
  if ((v.incompat_flags & ~kIncompatFlagSigned) != 0) {
    return Status(Errc::kUnsupported, "mavlink: unknown incompat flags " + hex2(v.incompat_flags) + " (msgid " +
                                          std::to_string(v.msgid) + ")");
  }
  const bool is_signed = (v.incompat_flags & kIncompatFlagSigned) != 0;
  v.frame_len = kHeaderLen + len + kChecksumLen + (is_signed ? kSignatureLen : 0);
  if (bytes.size() < v.frame_len) {
    return Status(Errc::kCorrupt, "mavlink: frame of " + std::to_string(v.frame_len) + " bytes truncated to " +
                                      std::to_string(bytes.size()) + " (msgid " + std::to_string(v.msgid) + ")");
  }
  const MessageInfo* info = findMessage(v.msgid);
  if (info == nullptr) {
    return Status(Errc::kUnsupported, "mavlink: unknown msgid " + std::to_string(v.msgid) + " (no CRC_EXTRA)");
  }
  if (len > info->max_len || len == 0) {
    return Status(Errc::kCorrupt, std::string("mavlink ") + info->name + ": payload length " + std::to_string(len) +
                                      " outside 1.." + std::to_string(info->max_len));
  }
  std::uint16_t crc = crcX25(bytes.subspan(1, kHeaderLen - 1 + len));
  crc = crcAccumulate(info->crc_extra, crc);
  const std::uint16_t got = static_cast<std::uint16_t>(bytes[kHeaderLen + len] | (bytes[kHeaderLen + len + 1] << 8));
  if (crc != got) {
    return Status(Errc::kCorrupt, std::string("mavlink ") + info->name + " seq " + std::to_string(v.sequence) +
                                      ": CRC " + hex4(got) + ", expected " + hex4(crc));
  }
  v.payload = bytes.subspan(kHeaderLen, len);
  return v;
}

bool unpack(const FrameView& frame, Heartbeat& m) noexcept {
  if (frame.msgid != kHeartbeatInfo.id) return false;
  std::array<std::uint8_t, kMaxPayloadLen> b;
  restorePayload(frame, b);
  m.custom_mode = getU32(b.data(), 0);
  m.type = b[4];
  m.autopilot = b[5];
  m.base_mode = b[6];
  m.system_status = b[7];
  m.mavlink_version = b[8];
  return true;
}

bool unpack(const FrameView& frame, Odometry& m) noexcept {
  if (frame.msgid != kOdometryInfo.id) return false;
  std::array<std::uint8_t, kMaxPayloadLen> b;
  restorePayload(frame, b);
  const std::uint8_t* p = b.data();
  m.time_usec = getU64(p, 0);
  m.x = getF32(p, 8);
  m.y = getF32(p, 12);
  m.z = getF32(p, 16);
  getF32s(p, 20, m.q);
  m.vx = getF32(p, 36);
  m.vy = getF32(p, 40);
  m.vz = getF32(p, 44);
  m.rollspeed = getF32(p, 48);
  m.pitchspeed = getF32(p, 52);
  m.yawspeed = getF32(p, 56);
  getF32s(p, 60, m.pose_covariance);
  getF32s(p, 144, m.velocity_covariance);
  m.frame_id = p[228];
  m.child_frame_id = p[229];
  m.reset_counter = p[230];
  m.estimator_type = p[231];
  m.quality = static_cast<std::int8_t>(p[232]);
  return true;
}

bool unpack(const FrameView& frame, VisionPositionEstimate& m) noexcept {
  if (frame.msgid != kVisionPositionEstimateInfo.id) return false;
  std::array<std::uint8_t, kMaxPayloadLen> b;
  restorePayload(frame, b);
  const std::uint8_t* p = b.data();
  m.usec = getU64(p, 0);
  m.x = getF32(p, 8);
  m.y = getF32(p, 12);
  m.z = getF32(p, 16);
  m.roll = getF32(p, 20);
  m.pitch = getF32(p, 24);
  m.yaw = getF32(p, 28);
  getF32s(p, 32, m.covariance);
  m.reset_counter = p[116];
  return true;
}

Eigen::Matrix3d rotationNedFromEnu() noexcept {
  Eigen::Matrix3d R;
  // north = y_enu, east = x_enu, down = -z_enu
  R << 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0;
  return R;
}

SE3 bodyPoseNed(const SE3& T_w_c, const FrameConvention& convention) noexcept {
  const SE3 T_ned_w(convention.R_ned_w, Eigen::Vector3d::Zero());
  return T_ned_w * T_w_c * convention.T_frd_cam.inverse();
}

Eigen::Vector3d eulerZyx(const Eigen::Matrix3d& R) noexcept {
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return {roll, pitch, yaw};
}

namespace {
std::uint64_t usecFromNs(std::int64_t t_ns) noexcept { return t_ns > 0 ? static_cast<std::uint64_t>(t_ns / 1000) : 0; }
}  // namespace

Odometry makeOdometry(std::int64_t t_ns, const SE3& T_ned_b, std::uint8_t reset_counter,
                      std::int8_t quality_percent) noexcept {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  Odometry m;
  m.time_usec = usecFromNs(t_ns);
  m.frame_id = kMavFrameLocalNed;
  m.child_frame_id = kMavFrameBodyFrd;
  const Eigen::Vector3d& t = T_ned_b.translation();
  m.x = static_cast<float>(t.x());
  m.y = static_cast<float>(t.y());
  m.z = static_cast<float>(t.z());
  const Eigen::Quaterniond& q = T_ned_b.unitQuaternion();
  m.q = {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())};
  m.vx = m.vy = m.vz = kNaN;
  m.rollspeed = m.pitchspeed = m.yawspeed = kNaN;
  m.pose_covariance.fill(0.0f);
  m.velocity_covariance.fill(0.0f);
  m.pose_covariance[0] = kNaN;
  m.velocity_covariance[0] = kNaN;
  m.reset_counter = reset_counter;
  m.estimator_type = kMavEstimatorTypeVision;
  m.quality = quality_percent;
  return m;
}

VisionPositionEstimate makeVisionPositionEstimate(std::int64_t t_ns, const SE3& T_ned_b,
                                                  std::uint8_t reset_counter) noexcept {
  VisionPositionEstimate m;
  m.usec = usecFromNs(t_ns);
  const Eigen::Vector3d& t = T_ned_b.translation();
  m.x = static_cast<float>(t.x());
  m.y = static_cast<float>(t.y());
  m.z = static_cast<float>(t.z());
  const Eigen::Vector3d rpy = eulerZyx(T_ned_b.rotationMatrix());
  m.roll = static_cast<float>(rpy.x());
  m.pitch = static_cast<float>(rpy.y());
  m.yaw = static_cast<float>(rpy.z());
  m.covariance.fill(0.0f);
  m.covariance[0] = std::numeric_limits<float>::quiet_NaN();
  m.reset_counter = reset_counter;
  return m;
}

}  // namespace flyvo::output::mavlink
