#include "flyvo/output/pose_sinks.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <span>
#include <utility>

#include "flyvo/core/clock.h"

namespace flyvo::output {

SE3 poseOf(const output::PoseMsg& pose) noexcept {
  const Eigen::Quaterniond q(pose.q_w_c[0], pose.q_w_c[1], pose.q_w_c[2], pose.q_w_c[3]);
  return SE3(q, Eigen::Vector3d(pose.p_w_c[0], pose.p_w_c[1], pose.p_w_c[2]));
}

// ---- TumLogSink --------------------------------------------------------------------------

namespace {

constexpr std::int64_t kNsPerS = 1'000'000'000;

// "<seconds>.<9 digits>", exact; returns the end of the text. Needs 22 bytes.
char* formatSeconds(char* p, char* end, std::int64_t t_ns) noexcept {
  std::uint64_t mag = t_ns < 0 ? static_cast<std::uint64_t>(-(t_ns + 1)) + 1 : static_cast<std::uint64_t>(t_ns);
  if (t_ns < 0) *p++ = '-';
  p = std::to_chars(p, end, mag / kNsPerS).ptr;
  *p++ = '.';
  std::uint64_t frac = mag % kNsPerS;
  for (int i = 8; i >= 0; --i) {
    p[i] = static_cast<char>('0' + frac % 10);
    frac /= 10;
  }
  return p + 9;
}

// Writes all of [data, data + n), retrying after signals and short writes. 0 or an errno.
int writeAll(int fd, const char* data, std::size_t n) noexcept {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    data += w;
    n -= static_cast<std::size_t>(w);
  }
  return 0;
}

constexpr char kTumHeader[] = "# timestamp(s) tx ty tz qx qy qz qw\n";

}  // namespace

Result<std::unique_ptr<TumLogSink>> TumLogSink::open(const std::string& path, std::size_t buffer_bytes) {
  if (buffer_bytes < kMaxLineBytes) {
    return Status(Errc::kInvalid, "trajectory log " + path + ": buffer of " + std::to_string(buffer_bytes) +
                                      " bytes, need at least " + std::to_string(kMaxLineBytes));
  }
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Status(errno == ENOENT ? Errc::kNotFound : Errc::kIo,
                  "trajectory log " + path + ": cannot create: " + std::strerror(errno));
  }
  std::unique_ptr<TumLogSink> sink(new TumLogSink());
  sink->fd_ = fd;
  sink->path_ = path;
  sink->buffer_ = std::make_unique<char[]>(buffer_bytes);
  sink->capacity_ = buffer_bytes;
  if (const int err = writeAll(fd, kTumHeader, sizeof kTumHeader - 1); err != 0) {
    return Status(Errc::kIo, "trajectory log " + path + ": write failed: " + std::strerror(err));
  }
  return sink;
}

TumLogSink::~TumLogSink() {
  flush();
  if (fd_ >= 0) ::close(fd_);
}

void TumLogSink::append(const char* text, std::size_t n) noexcept {
  if (capacity_ - used_ < n) flush();
  std::memcpy(buffer_.get() + used_, text, n);
  used_ += n;
}

void TumLogSink::onPose(const output::PoseMsg& pose) {
  if (!pose.pose_valid) {
    ++stats_.skipped_invalid;
    return;
  }
  char line[kMaxLineBytes];
  char* const end = line + sizeof line;
  if (have_reset_ && pose.reset_counter != last_reset_counter_) {
    // A new world frame: readers skip the comment, people reading the file see the cut.
    constexpr char kMark[] = "# reset_counter ";
    char* p = std::copy(kMark, kMark + sizeof kMark - 1, line);
    p = std::to_chars(p, end, static_cast<unsigned>(pose.reset_counter)).ptr;
    constexpr char kTail[] = ": new world frame\n";
    p = std::copy(kTail, kTail + sizeof kTail - 1, p);
    append(line, static_cast<std::size_t>(p - line));
    ++stats_.world_resets;
  }
  have_reset_ = true;
  last_reset_counter_ = pose.reset_counter;
  if (have_last_ && pose.t_ns <= last_t_ns_) {
    ++stats_.skipped_time;
    return;
  }
  char* p = formatSeconds(line, end, pose.t_ns);
  // Same order as the TUM format: position, then the quaternion's vector part, then w.
  const double values[7] = {pose.p_w_c[0], pose.p_w_c[1], pose.p_w_c[2], pose.q_w_c[1],
                            pose.q_w_c[2], pose.q_w_c[3], pose.q_w_c[0]};
  for (double v : values) {
    *p++ = ' ';
    // Shortest round-trip digits take at most 24 characters ("-2.2250738585072014e-308").
    p = std::to_chars(p, end, v).ptr;
  }
  *p++ = '\n';
  append(line, static_cast<std::size_t>(p - line));
  have_last_ = true;
  last_t_ns_ = pose.t_ns;
  ++stats_.lines;
}

void TumLogSink::flush() {
  if (used_ == 0 || fd_ < 0) return;
  const int err = writeAll(fd_, buffer_.get(), used_);
  if (err != 0) {
    ++stats_.write_errors;
    if (first_errno_ == 0) first_errno_ = err;
  } else {
    ++stats_.writes;
  }
  // On an error the lines are dropped: keeping them would only grow a backlog the disk refuses.
  used_ = 0;
}

Status TumLogSink::status() const {
  if (first_errno_ == 0) return Status::ok();
  return Status(Errc::kIo, "trajectory log " + path_ + ": write failed: " + std::strerror(first_errno_) + " (" +
                               std::to_string(stats_.write_errors) + " failed writes)");
}

// ---- MavlinkSink -------------------------------------------------------------------------

namespace {
constexpr std::uint8_t kMavStateStandby = 3;
constexpr std::uint8_t kMavStateCritical = 5;
constexpr auto kTrackingStateTracking = static_cast<std::uint8_t>(PoseState::kTracking);
constexpr auto kTrackingStateLost = static_cast<std::uint8_t>(PoseState::kLost);
}  // namespace

Result<std::unique_ptr<MavlinkSink>> MavlinkSink::create(const MavlinkSinkConfig& config) {
  if (config.heartbeat_period_ns <= 0) {
    return Status(Errc::kInvalid, "mavlink: heartbeat period must be > 0 ns");
  }
  if (config.system_id == 0) return Status(Errc::kInvalid, "mavlink: system_id must be 1..255");
  auto udp = UdpSender::open(config.udp);
  if (!udp) return Status(udp.status().code(), "mavlink: " + udp.status().message());
  return std::unique_ptr<MavlinkSink>(new MavlinkSink(config, std::move(*udp)));
}

MavlinkSink::MavlinkSink(const MavlinkSinkConfig& config, UdpSender udp)
    : config_(config), udp_(std::move(udp)), encoder_(config.system_id, config.component_id) {}

std::int64_t MavlinkSink::now() const noexcept { return config_.clock != nullptr ? config_.clock() : nowNs(); }

void MavlinkSink::send(std::size_t n) noexcept {
  if (!udp_.send(std::span<const std::uint8_t>(frame_.data(), n))) ++stats_.send_failures;
}

void MavlinkSink::maybeHeartbeat() noexcept {
  const std::int64_t t = now();
  if (have_heartbeat_ && t - last_heartbeat_ns_ < config_.heartbeat_period_ns) return;
  // Keep the 1 Hz grid instead of drifting by the pose spacing; after a long gap, restart it.
  last_heartbeat_ns_ = have_heartbeat_ && t - last_heartbeat_ns_ < 2 * config_.heartbeat_period_ns
                           ? last_heartbeat_ns_ + config_.heartbeat_period_ns
                           : t;
  have_heartbeat_ = true;
  mavlink::Heartbeat hb;
  hb.system_status = system_status_;
  // The buffer holds kMaxFrameLen bytes, so encoding cannot fail.
  if (auto n = encoder_.encode(hb, frame_)) {
    send(*n);
    ++stats_.heartbeats;
  }
}

mavlink::Odometry MavlinkSink::makeOdometry(const output::PoseMsg& pose, const output::PoseMsg* previous,
                                            const MavlinkSinkConfig& config) noexcept {
  const SE3 T_ned_b = mavlink::bodyPoseNed(poseOf(pose), config.convention);
  const float quality = std::clamp(std::round(pose.quality * 100.0f), 1.0f, 100.0f);
  mavlink::Odometry m =
      mavlink::makeOdometry(pose.t_ns, T_ned_b, pose.reset_counter, static_cast<std::int8_t>(quality));
  if (previous == nullptr || !previous->pose_valid || previous->reset_counter != pose.reset_counter) return m;
  const std::int64_t dt_ns = pose.t_ns - previous->t_ns;
  if (dt_ns <= 0 || dt_ns > config.max_velocity_gap_ns) return m;
  const double dt = static_cast<double>(dt_ns) * 1e-9;
  const SE3 T_ned_b0 = mavlink::bodyPoseNed(poseOf(*previous), config.convention);
  // ODOMETRY with child_frame_id BODY_FRD wants the twist in the body frame.
  const Eigen::Matrix3d R_b_ned = T_ned_b.rotationMatrix().transpose();
  const Eigen::Vector3d v_b = R_b_ned * ((T_ned_b.translation() - T_ned_b0.translation()) / dt);
  const Eigen::Vector3d w_b = logSO3(T_ned_b0.unitQuaternion().conjugate() * T_ned_b.unitQuaternion()) / dt;
  m.vx = static_cast<float>(v_b.x());
  m.vy = static_cast<float>(v_b.y());
  m.vz = static_cast<float>(v_b.z());
  m.rollspeed = static_cast<float>(w_b.x());
  m.pitchspeed = static_cast<float>(w_b.y());
  m.yawspeed = static_cast<float>(w_b.z());
  return m;
}

void MavlinkSink::onPose(const output::PoseMsg& pose) {
  system_status_ = pose.pose_valid || pose.state == kTrackingStateTracking ? mavlink::kMavStateActive
                   : pose.state == kTrackingStateLost                      ? kMavStateCritical
                                                                           : kMavStateStandby;
  maybeHeartbeat();
  if (!pose.pose_valid) {
    // A pose after a lost stretch may have jumped (relocalisation): no velocity across it.
    have_previous_ = false;
    ++stats_.skipped_invalid;
    return;
  }
  if (config_.odometry) {
    const mavlink::Odometry m = makeOdometry(pose, have_previous_ ? &previous_ : nullptr, config_);
    if (auto n = encoder_.encode(m, frame_)) {
      send(*n);
      ++stats_.odometry;
    }
  }
  if (config_.vision_position_estimate) {
    const SE3 T_ned_b = mavlink::bodyPoseNed(poseOf(pose), config_.convention);
    const mavlink::VisionPositionEstimate v =
        mavlink::makeVisionPositionEstimate(pose.t_ns, T_ned_b, pose.reset_counter);
    if (auto n = encoder_.encode(v, frame_)) {
      send(*n);
      ++stats_.vision_position;
    }
  }
  previous_ = pose;
  have_previous_ = true;
}

void MavlinkSink::flush() { maybeHeartbeat(); }

}  // namespace flyvo::output
