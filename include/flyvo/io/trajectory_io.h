#pragma once
// Trajectory files: TUM (read/write), EuRoC/ASL ground-truth CSV (ASL and open_vins column
// layouts), KITTI odometry poses (+ times.txt) and UZH VAMR poses.txt (cam_T_w, axis-angle).
// Every reader returns camera poses T_w_c stamped in int64 ns, strictly increasing in time.
// Errors name the file and, for parse errors, the line. An empty file is an error.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"

namespace flyvo::io {

enum class TrajectoryFormat {
  kAuto,
  kTum,      // "t tx ty tz qx qy qz qw", t in seconds, '#' comments
  kEuroc,    // "t_ns,px,py,pz,qw,qx,qy,qz[,...]" (ASL state_groundtruth / open_vins csv)
  kKitti,    // 12 numbers per line, row-major [R|t] of T_w_c; times from times.txt
  kUzhVamr,  // "wx wy wz tx ty tz": axis-angle + t of cam_T_w; timestamps from a rate
};

const char* trajectoryFormatName(TrajectoryFormat format);

struct TrajectoryReadOptions {
  TrajectoryFormat format = TrajectoryFormat::kAuto;
  // When set, the file holds body poses T_w_b (EuRoC ground truth is the IMU/body frame) and
  // the reader returns T_w_c = T_w_b * T_imu_cam. Applies to every format.
  std::optional<SE3> T_imu_cam;
  // KITTI: times.txt (seconds, one per pose line). Empty: looked for beside the poses file,
  // in its parent folder, and at <parent>/sequences/<stem>/times.txt (the KITTI layout).
  std::string kitti_times_path;
  // UZH VAMR has no timestamps: pose line i (1-based) is at t0 + (i-1)/rate.
  double vamr_rate_hz = 30.0;
  std::int64_t vamr_t0_ns = 0;
};

Result<Trajectory> readTum(const std::string& path, const TrajectoryReadOptions& options = {});
Result<Trajectory> readEurocCsv(const std::string& path, const TrajectoryReadOptions& options = {});
Result<Trajectory> readKittiPoses(const std::string& path, const TrajectoryReadOptions& options = {});
Result<Trajectory> readUzhVamrPoses(const std::string& path, const TrajectoryReadOptions& options = {});

// Looks at the first data line (commas -> EuRoC; 8 fields -> TUM; 12 -> KITTI; 6 -> UZH VAMR).
Result<TrajectoryFormat> detectTrajectoryFormat(const std::string& path);

// Uses options.format, or detects it when kAuto.
Result<Trajectory> readTrajectoryAuto(const std::string& path, const TrajectoryReadOptions& options = {});

// Writes TUM with t to 9 decimals (exact ns) and shortest round-trip digits for the pose.
Status writeTum(const std::string& path, const Trajectory& trajectory);

// Index of the pose nearest in time to t_ns, or -1 if none is within max_dt_ns. Trajectory
// must be sorted by time (every reader's output is). Binary search, no allocation.
std::ptrdiff_t nearestPoseIndex(const Trajectory& trajectory, std::int64_t t_ns, std::int64_t max_dt_ns);

}  // namespace flyvo::io
