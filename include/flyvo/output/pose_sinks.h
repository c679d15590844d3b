#pragma once
// The pipeline's pose sinks, run on its output thread: a TUM trajectory log and a MAVLink v2
// stream over UDP for PX4 / ArduPilot external-vision fusion.
//
// Both are created (and every buffer and socket opened) at start-up by a factory that returns
// a Status naming what failed; onPose() and flush() then allocate nothing. They know the pose
// message (pose_sink.h), not the pipeline that sends it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "flyvo/geometry/se3.h"
#include "flyvo/output/mavlink.h"
#include "flyvo/output/pose_sink.h"
#include "flyvo/output/udp_sender.h"

namespace flyvo::output {

// The camera pose of a message (T_w_c), from its quaternion and position fields.
SE3 poseOf(const output::PoseMsg& pose) noexcept;

// ---- TUM trajectory log ------------------------------------------------------------------

struct TumLogStats {
  std::uint64_t lines = 0;            // pose lines written to the buffer
  std::uint64_t skipped_invalid = 0;  // poses with pose_valid == false
  std::uint64_t skipped_time = 0;     // timestamps not after the last line's (TUM needs increasing t)
  std::uint64_t world_resets = 0;     // reset_counter changes, marked by a '#' comment line
  std::uint64_t writes = 0;           // write(2) calls that wrote something
  std::uint64_t write_errors = 0;
};

// Lines "t tx ty tz qx qy qz qw" (t in seconds with 9 decimals, the pose with the shortest
// digits that read back to the same double), as io::writeTum writes them and io::readTum reads
// them. onPose() formats into a buffer sized at open(); flush() hands the buffer to write(2),
// without fsync: after a crash of the process (not of the kernel) the file holds every line up
// to the last flush, and only whole lines. A buffer that fills up before flush() is written out
// early rather than dropping poses.
class TumLogSink final : public output::PoseSink {
 public:
  static constexpr std::size_t kMaxLineBytes = 192;

  // Creates or truncates `path` and writes the header comment. buffer_bytes: at least
  // kMaxLineBytes; a second of poses at 70 Hz takes about 8 KiB.
  static Result<std::unique_ptr<TumLogSink>> open(const std::string& path, std::size_t buffer_bytes = 64 * 1024);
  ~TumLogSink() override;
  TumLogSink(const TumLogSink&) = delete;
  TumLogSink& operator=(const TumLogSink&) = delete;

  void onPose(const output::PoseMsg& pose) override;
  void flush() override;

  const TumLogStats& stats() const noexcept { return stats_; }
  // The first write error, naming the file (ok when none happened).
  Status status() const;
  const std::string& path() const noexcept { return path_; }

 private:
  TumLogSink() = default;
  void append(const char* text, std::size_t n) noexcept;

  int fd_ = -1;
  std::string path_;
  std::unique_ptr<char[]> buffer_;
  std::size_t capacity_ = 0;
  std::size_t used_ = 0;
  bool have_last_ = false;
  std::int64_t last_t_ns_ = 0;
  bool have_reset_ = false;
  std::uint8_t last_reset_counter_ = 0;
  int first_errno_ = 0;
  TumLogStats stats_;
};

// ---- MAVLink -----------------------------------------------------------------------------

struct MavlinkSinkConfig {
  UdpSenderConfig udp;
  std::uint8_t system_id = 1;
  std::uint8_t component_id = mavlink::kMavCompIdVisualInertialOdometry;
  bool odometry = true;                   // ODOMETRY (#331) per valid pose
  bool vision_position_estimate = false;  // VISION_POSITION_ESTIMATE (#102) per valid pose
  // Camera mount (T_frd_cam, body FRD) and the VO world's orientation in local NED.
  mavlink::FrameConvention convention;
  std::int64_t heartbeat_period_ns = 1'000'000'000;
  // Velocities come from the previous pose when it is valid and at most this old; else NaN.
  std::int64_t max_velocity_gap_ns = 200'000'000;
  // Monotonic clock for the heartbeat; nullptr: flyvo::nowNs. Tests inject their own.
  std::int64_t (*clock)() = nullptr;
};

struct MavlinkSinkStats {
  std::uint64_t heartbeats = 0;
  std::uint64_t odometry = 0;
  std::uint64_t vision_position = 0;
  std::uint64_t skipped_invalid = 0;
  std::uint64_t send_failures = 0;  // datagrams the socket refused or dropped
};

// HEARTBEAT every heartbeat_period_ns (checked in onPose() and flush(), so it keeps going while
// the tracker is lost), ODOMETRY and optionally VISION_POSITION_ESTIMATE for each valid pose.
// ODOMETRY: frame_id LOCAL_NED, child_frame_id BODY_FRD; position and attitude of the body in
// local NED; linear velocity in the body frame and angular rates by finite difference with the
// previous pose, when it was valid, of the same world frame and at most max_velocity_gap_ns
// older (else NaN: unknown); pose covariance
// unknown (NaN) and quality = tracking quality in percent (1..100); reset_counter from the
// message, so the autopilot drops its VO history when the VO world frame changes. Nothing but
// heartbeats is sent while the tracker has no pose (HEARTBEAT.system_status says why:
// STANDBY before the first pose, ACTIVE while tracking, CRITICAL when lost).
class MavlinkSink final : public output::PoseSink {
 public:
  static Result<std::unique_ptr<MavlinkSink>> create(const MavlinkSinkConfig& config);
  ~MavlinkSink() override = default;
  MavlinkSink(const MavlinkSink&) = delete;
  MavlinkSink& operator=(const MavlinkSink&) = delete;

  void onPose(const output::PoseMsg& pose) override;
  void flush() override;

  const MavlinkSinkStats& stats() const noexcept { return stats_; }
  std::uint16_t localPort() const noexcept { return udp_.localPort(); }
  const MavlinkSinkConfig& config() const noexcept { return config_; }

  // The ODOMETRY message for `pose` given the previous valid pose of the same world frame
  // (nullptr: none), as onPose() sends it. Pure; for tests and ground tools.
  static mavlink::Odometry makeOdometry(const output::PoseMsg& pose, const output::PoseMsg* previous,
                                        const MavlinkSinkConfig& config) noexcept;

 private:
  MavlinkSink(const MavlinkSinkConfig& config, UdpSender udp);
  void maybeHeartbeat() noexcept;
  void send(std::size_t n) noexcept;
  std::int64_t now() const noexcept;

  MavlinkSinkConfig config_;
  UdpSender udp_;
  mavlink::Encoder encoder_;
  std::array<std::uint8_t, mavlink::kMaxFrameLen> frame_{};
  bool have_heartbeat_ = false;
  std::int64_t last_heartbeat_ns_ = 0;
  std::uint8_t system_status_ = 3;  // MAV_STATE_STANDBY until a pose is tracked
  bool have_previous_ = false;
  output::PoseMsg previous_;
  MavlinkSinkStats stats_;
};

}  // namespace flyvo::output
