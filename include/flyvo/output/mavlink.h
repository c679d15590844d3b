#pragma once
// MAVLink v2 output: HEARTBEAT, ODOMETRY and VISION_POSITION_ESTIMATE, framed by hand (Debian
// packages no C MAVLink library), plus the frame convention that turns a VO camera pose into the
// body pose a flight controller expects.
//
// Wire format (v2, unsigned): STX 0xFD, payload length, incompat flags, compat flags, sequence,
// system id, component id, 24-bit message id (little-endian), payload, CRC-16/MCRF4XX (the
// MAVLink "X.25" CRC: poly 0x1021 reflected, init 0xFFFF) over everything after STX plus the
// message's CRC_EXTRA byte. Payload fields are little-endian, sorted by type size (largest
// first, stable), with extension fields appended in declaration order; trailing zero bytes of
// the payload are not sent (at least one byte always is). Message lengths and CRC_EXTRA values
// are those of the official common.xml / minimal.xml definitions; the tests recompute every
// CRC_EXTRA from the field lists and cross-check the frames with an independent decoder.
//
// Encoding writes into a caller's buffer and allocates nothing; errors are reported with a
// Status only when the buffer is too small, which is a configuration bug.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::output::mavlink {

inline constexpr std::uint8_t kStxV2 = 0xFD;
inline constexpr std::size_t kHeaderLen = 10;  // STX .. msgid
inline constexpr std::size_t kChecksumLen = 2;
inline constexpr std::size_t kSignatureLen = 13;
inline constexpr std::size_t kMaxPayloadLen = 255;
// Big enough for any v2 frame, signed or not: size output buffers with this.
inline constexpr std::size_t kMaxFrameLen = kHeaderLen + kMaxPayloadLen + kChecksumLen + kSignatureLen;
inline constexpr std::uint8_t kIncompatFlagSigned = 0x01;

// The enum values flyvo sends (common.xml / minimal.xml).
inline constexpr std::uint8_t kMavTypeOnboardController = 18;
inline constexpr std::uint8_t kMavTypeCamera = 30;
inline constexpr std::uint8_t kMavAutopilotInvalid = 8;
inline constexpr std::uint8_t kMavStateActive = 4;
inline constexpr std::uint8_t kMavFrameLocalNed = 1;
inline constexpr std::uint8_t kMavFrameBodyFrd = 12;
inline constexpr std::uint8_t kMavFrameLocalFrd = 20;
inline constexpr std::uint8_t kMavEstimatorTypeVision = 2;
inline constexpr std::uint8_t kMavEstimatorTypeVio = 3;
inline constexpr std::uint8_t kMavCompIdVisualInertialOdometry = 197;
inline constexpr std::uint8_t kMavlinkVersion = 3;  // HEARTBEAT.mavlink_version

struct MessageInfo {
  std::uint32_t id;
  const char* name;
  std::uint8_t crc_extra;
  std::uint8_t min_len;  // base fields only (MAVLink 1 length)
  std::uint8_t max_len;  // with extensions
};

inline constexpr MessageInfo kHeartbeatInfo{0, "HEARTBEAT", 50, 9, 9};
inline constexpr MessageInfo kVisionPositionEstimateInfo{102, "VISION_POSITION_ESTIMATE", 158, 32, 117};
inline constexpr MessageInfo kOdometryInfo{331, "ODOMETRY", 91, 230, 233};

// The messages this library knows, or nullptr.
const MessageInfo* findMessage(std::uint32_t msgid) noexcept;

// CRC-16/MCRF4XX as MAVLink uses it.
inline std::uint16_t crcAccumulate(std::uint8_t byte, std::uint16_t crc) noexcept {
  std::uint8_t tmp = static_cast<std::uint8_t>(byte ^ static_cast<std::uint8_t>(crc & 0xFF));
  tmp = static_cast<std::uint8_t>(tmp ^ static_cast<std::uint8_t>(tmp << 4));
  return static_cast<std::uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
}
std::uint16_t crcX25(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0xFFFF) noexcept;

// ---- messages (field names as in the XML) ----------------------------------------------------

struct Heartbeat {
  std::uint32_t custom_mode = 0;
  std::uint8_t type = kMavTypeOnboardController;
  std::uint8_t autopilot = kMavAutopilotInvalid;
  std::uint8_t base_mode = 0;
  std::uint8_t system_status = kMavStateActive;
  std::uint8_t mavlink_version = kMavlinkVersion;
};

// Pose of child_frame_id in frame_id; q is (w, x, y, z). A covariance whose first element is
// NaN means "unknown".
struct Odometry {
  std::uint64_t time_usec = 0;
  std::uint8_t frame_id = kMavFrameLocalNed;
  std::uint8_t child_frame_id = kMavFrameBodyFrd;
  float x = 0.0f, y = 0.0f, z = 0.0f;
  std::array<float, 4> q{1.0f, 0.0f, 0.0f, 0.0f};
  float vx = 0.0f, vy = 0.0f, vz = 0.0f;
  float rollspeed = 0.0f, pitchspeed = 0.0f, yawspeed = 0.0f;
  std::array<float, 21> pose_covariance{};
  std::array<float, 21> velocity_covariance{};
  std::uint8_t reset_counter = 0;                         // extension
  std::uint8_t estimator_type = kMavEstimatorTypeVision;  // extension
  std::int8_t quality = 0;                                // extension, percent; 0 = unknown
};

// Euler angles are ZYX (yaw, then pitch, then roll), body to local NED.
struct VisionPositionEstimate {
  std::uint64_t usec = 0;
  float x = 0.0f, y = 0.0f, z = 0.0f;
  float roll = 0.0f, pitch = 0.0f, yaw = 0.0f;
  std::array<float, 21> covariance{};  // extension; row-major upper triangle of 6x6
  std::uint8_t reset_counter = 0;      // extension
};

// ---- encoding ----------------------------------------------------------------------------

// One per link endpoint: owns the sequence number, which goes up by one per frame and wraps.
class Encoder {
 public:
  Encoder(std::uint8_t system_id, std::uint8_t component_id) noexcept
      : system_id_(system_id), component_id_(component_id) {}

  // Each writes one complete frame at the start of `out` and returns its length. `out` must
  // hold kMaxFrameLen bytes (a smaller buffer that still fits this frame is accepted). The
  // sequence number advances only on success.
  Result<std::size_t> encode(const Heartbeat& msg, std::span<std::uint8_t> out);
  Result<std::size_t> encode(const Odometry& msg, std::span<std::uint8_t> out);
  Result<std::size_t> encode(const VisionPositionEstimate& msg, std::span<std::uint8_t> out);

  std::uint8_t nextSequence() const noexcept { return sequence_; }
  std::uint8_t systemId() const noexcept { return system_id_; }
  std::uint8_t componentId() const noexcept { return component_id_; }

 private:
  template <typename Message>
  Result<std::size_t> encodeMessage(const MessageInfo& info, const Message& msg, std::span<std::uint8_t> out);

  std::uint8_t system_id_;
  std::uint8_t component_id_;
  std::uint8_t sequence_ = 0;
};

// Payload serialisers in wire order, untruncated; return the full length (info.max_len).
// `out` must hold at least that many bytes.
std::size_t packPayload(const Heartbeat& msg, std::uint8_t* out) noexcept;
std::size_t packPayload(const Odometry& msg, std::uint8_t* out) noexcept;
std::size_t packPayload(const VisionPositionEstimate& msg, std::uint8_t* out) noexcept;

// ---- decoding (for tests, loopback checks and ground tools) ----------------------------------

struct FrameView {
  std::uint8_t incompat_flags = 0;
  std::uint8_t compat_flags = 0;
  std::uint8_t sequence = 0;
  std::uint8_t system_id = 0;
  std::uint8_t component_id = 0;
  std::uint32_t msgid = 0;
  std::span<const std::uint8_t> payload;  // as sent (possibly truncated); borrows the input
  std::size_t frame_len = 0;              // bytes this frame occupies in the input
};

// Parses the frame at the start of `bytes`. Errors: not a v2 frame, truncated input, unknown
// message id (its CRC_EXTRA is unknown), payload longer than the message allows, bad CRC.
Result<FrameView> parseFrame(std::span<const std::uint8_t> bytes);

// Fill a message from a payload, restoring truncated trailing zeros. False if `frame` carries
// another message id.
bool unpack(const FrameView& frame, Heartbeat& out) noexcept;
bool unpack(const FrameView& frame, Odometry& out) noexcept;
bool unpack(const FrameView& frame, VisionPositionEstimate& out) noexcept;

// ---- frame conventions -------------------------------------------------------------------

// How a VO world frame and the camera sit relative to the vehicle:
//  - T_frd_cam: camera pose in the body frame (FRD: x forward, y right, z down), from the mount;
//  - R_ned_w: rotation taking world-frame vectors into the local NED frame (for a gravity-
//    aligned, z-up ENU world, rotationNedFromEnu()). Translation between the origins is zero:
//    the local NED origin is the VO world origin.
struct FrameConvention {
  SE3 T_frd_cam;
  Eigen::Matrix3d R_ned_w = Eigen::Matrix3d::Identity();
};

Eigen::Matrix3d rotationNedFromEnu() noexcept;

// Body pose in local NED: T_ned_b = [R_ned_w | 0] * T_w_c * T_frd_cam^-1.
SE3 bodyPoseNed(const SE3& T_w_c, const FrameConvention& convention) noexcept;

// ODOMETRY for a body pose in local NED, velocities and covariances unknown (NaN) unless
// filled in later. time_usec comes from t_ns, the sample (exposure) time.
Odometry makeOdometry(std::int64_t t_ns, const SE3& T_ned_b, std::uint8_t reset_counter,
                      std::int8_t quality_percent) noexcept;

// VISION_POSITION_ESTIMATE for the same pose, covariance unknown.
VisionPositionEstimate makeVisionPositionEstimate(std::int64_t t_ns, const SE3& T_ned_b,
                                                  std::uint8_t reset_counter) noexcept;

// ZYX Euler angles (roll, pitch, yaw) of a rotation matrix, as VISION_POSITION_ESTIMATE wants.
Eigen::Vector3d eulerZyx(const Eigen::Matrix3d& R) noexcept;

}  // namespace flyvo::output::mavlink
