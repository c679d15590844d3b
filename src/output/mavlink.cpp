#include "flyvo/output/mavlink.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <concepts>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <type_traits>

namespace flyvo::output::mavlink {
namespace {

// Little-endian field access, independent of the host's byte order; one overload a wire type.
void put(std::uint8_t* p, std::size_t off, std::uint8_t v) noexcept { p[off] = v; }
void put(std::uint8_t* p, std::size_t off, std::int8_t v) noexcept { p[off] = static_cast<std::uint8_t>(v); }
template <std::unsigned_integral T>
void put(std::uint8_t* p, std::size_t off, T v) noexcept {
  for (std::size_t i = 0; i < sizeof(T); ++i) p[off + i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put(std::uint8_t* p, std::size_t off, float v) noexcept { put(p, off, std::bit_cast<std::uint32_t>(v)); }
template <std::size_t N>
void put(std::uint8_t* p, std::size_t off, const std::array<float, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i) put(p, off + 4 * i, v[i]);
}

void get(const std::uint8_t* p, std::size_t off, std::uint8_t& v) noexcept { v = p[off]; }
void get(const std::uint8_t* p, std::size_t off, std::int8_t& v) noexcept { v = static_cast<std::int8_t>(p[off]); }
template <std::unsigned_integral T>
void get(const std::uint8_t* p, std::size_t off, T& v) noexcept {
  v = 0;
  for (std::size_t i = sizeof(T); i-- > 0;) v = static_cast<T>((v << 8) | p[off + i]);
}
void get(const std::uint8_t* p, std::size_t off, float& v) noexcept {
  std::uint32_t bits = 0;
  get(p, off, bits);
  v = std::bit_cast<float>(bits);
}
template <std::size_t N>
void get(const std::uint8_t* p, std::size_t off, std::array<float, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i) get(p, off + 4 * i, v[i]);
}

// MAVLink sends the fields sorted by type size, largest first, extensions last, each right
// after the previous one: the order gives every offset.
template <typename... T>
void putFields(std::uint8_t* p, const T&... v) noexcept {
  std::size_t off = 0;
  ((put(p, off, v), off += sizeof(T)), ...);
}
template <typename... T>
void getFields(const std::uint8_t* p, T&... v) noexcept {
  std::size_t off = 0;
  ((get(p, off, v), off += sizeof(T)), ...);
}

// Each message's fields in wire order, written once for packing and unpacking.
template <typename M, typename Fields>
requires std::same_as<std::remove_const_t<M>, Heartbeat>
void wireFields(M& m, Fields&& fields) {
  fields(m.custom_mode, m.type, m.autopilot, m.base_mode, m.system_status, m.mavlink_version);
}
template <typename M, typename Fields>
requires std::same_as<std::remove_const_t<M>, Odometry>
void wireFields(M& m, Fields&& fields) {
  fields(m.time_usec, m.x, m.y, m.z, m.q, m.vx, m.vy, m.vz, m.rollspeed, m.pitchspeed, m.yawspeed, m.pose_covariance,
         m.velocity_covariance, m.frame_id, m.child_frame_id, m.reset_counter, m.estimator_type, m.quality);
}
template <typename M, typename Fields>
requires std::same_as<std::remove_const_t<M>, VisionPositionEstimate>
void wireFields(M& m, Fields&& fields) {
  fields(m.usec, m.x, m.y, m.z, m.roll, m.pitch, m.yaw, m.covariance, m.reset_counter);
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
    case kHeartbeatInfo.id: return &kHeartbeatInfo;
    case kVisionPositionEstimateInfo.id: return &kVisionPositionEstimateInfo;
    case kOdometryInfo.id: return &kOdometryInfo;
    default: return nullptr;
  }
}

std::uint16_t crcX25(std::span<const std::uint8_t> bytes, std::uint16_t crc) noexcept {
  for (std::uint8_t b : bytes) crc = crcAccumulate(b, crc);
  return crc;
}

namespace {
template <typename Message>
std::size_t packFields(const Message& m, const MessageInfo& info, std::uint8_t* p) noexcept {
  wireFields(m, [p](const auto&... v) { putFields(p, v...); });
  return info.max_len;
}
}  // namespace

std::size_t packPayload(const Heartbeat& m, std::uint8_t* p) noexcept { return packFields(m, kHeartbeatInfo, p); }
std::size_t packPayload(const Odometry& m, std::uint8_t* p) noexcept { return packFields(m, kOdometryInfo, p); }
std::size_t packPayload(const VisionPositionEstimate& m, std::uint8_t* p) noexcept {
  return packFields(m, kVisionPositionEstimateInfo, p);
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
  while (len > 1 && f[kHeaderLen + len - 1] == 0) --len;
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

namespace {
template <typename Message>
bool unpackFields(const FrameView& frame, const MessageInfo& info, Message& m) noexcept {
  if (frame.msgid != info.id) return false;
  std::array<std::uint8_t, kMaxPayloadLen> b;
  restorePayload(frame, b);
  const std::uint8_t* p = b.data();
  wireFields(m, [p](auto&... v) { getFields(p, v...); });
  return true;
}
}  // namespace

bool unpack(const FrameView& frame, Heartbeat& m) noexcept { return unpackFields(frame, kHeartbeatInfo, m); }
bool unpack(const FrameView& frame, Odometry& m) noexcept { return unpackFields(frame, kOdometryInfo, m); }
bool unpack(const FrameView& frame, VisionPositionEstimate& m) noexcept {
  return unpackFields(frame, kVisionPositionEstimateInfo, m);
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
