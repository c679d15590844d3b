#pragma once
// Trajectory evaluation: how far an estimated trajectory is from ground truth, in the shape of
// OpenVINS's ov_eval and the KITTI odometry devkit.
//
//   associate()  pairs estimate and ground-truth poses by nearest timestamp, within a tolerance;
//   align()      fits the ground-truth-from-estimate transform (Umeyama SE(3)/Sim(3), or
//                position + yaw), optionally on the first N matched poses only;
//   evaluate()   runs both, then computes ATE, RPE over path lengths and per frame, and the
//                scale and its drift, and keeps per-pose errors for the file writers.
//
// Every function reports bad input through Status/Result; nothing throws or exits. This is
// offline analysis code: it allocates freely and must not be called on the per-frame path.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"

namespace flyvo::eval {

// ---------------------------------------------------------------------------------------------
// Association

struct AssociationOptions {
  // Largest |t_est - t_gt| accepted for a pair. EuRoC ground-truth stamps differ from camera
  // stamps by up to 256 ns, so any tolerance above a microsecond works there.
  std::int64_t max_dt_ns = 10'000'000;
};

struct MatchedPair {
  int est_index = -1;      // into the estimate trajectory
  int gt_index = -1;       // into the ground-truth trajectory
  std::int64_t dt_ns = 0;  // t_est - t_gt
};

struct Association {
  std::vector<MatchedPair> pairs;  // increasing in time; each gt pose used at most once
  std::int64_t max_abs_dt_ns = 0;  // worst |dt| among the pairs
};

// Nearest-neighbour association. Both trajectories must have strictly increasing stamps.
// When two estimates pick the same ground-truth pose the closer one keeps it. Fails with a
// message that gives both time ranges when they do not overlap, or when no pair is within
// max_dt_ns. An empty result is never returned as success.
Result<Association> associate(const Trajectory& estimate, const Trajectory& groundtruth,
                              const AssociationOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Alignment

enum class AlignMode {
  kNone,    // compare in the estimate's own frame
  kSE3,     // rotation + translation (stereo/VIO: metric scale)
  kSim3,    // rotation + translation + scale (monocular)
  kPosYaw,  // translation + rotation about world z (gravity known, e.g. VIO with z up)
};

const char* alignModeName(AlignMode mode);
// Accepts "none", "se3", "sim3", "posyaw"; the error lists the accepted names.
Result<AlignMode> parseAlignMode(std::string_view name);

// p_gt = scale * R_gt_est * p_est + t_gt_est: maps the estimate's world into ground truth's.
struct Sim3Transform {
  Eigen::Matrix3d R_gt_est = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_gt_est = Eigen::Vector3d::Zero();
  double scale = 1.0;

  Eigen::Vector3d apply(const Eigen::Vector3d& p_est) const { return scale * (R_gt_est * p_est) + t_gt_est; }
  // The camera pose of an estimate expressed in the ground-truth world (the scale applies to
  // the position only; orientations are unchanged by scale).
  SE3 apply(const SE3& T_west_c) const {
    return SE3(Eigen::Matrix3d(R_gt_est * T_west_c.rotationMatrix()), apply(T_west_c.translation()));
  }
};

struct AlignOptions {
  AlignMode mode = AlignMode::kSim3;
  // Fit on the first N matched poses only (0 = all). N = 1 aligns the first pose exactly
  // (se3, posyaw; sim3 needs N >= 3), as KITTI-style "origin alignment" does.
  int first_n = 0;
};

struct Alignment {
  AlignMode mode = AlignMode::kNone;
  int poses_used = 0;
  Sim3Transform T_gt_est;
};

// Fits T_gt_est from matched estimate/ground-truth poses (same length, paired by index).
// Positions drive the fit, as in Umeyama (1991); with first_n = 1 the first orientation is
// used as well. Fails when there are too few poses, or when the positions do not fix the
// transform (all equal; collinear for se3/sim3).
Result<Alignment> align(const std::vector<SE3>& T_west_c, const std::vector<SE3>& T_wgt_c, const AlignOptions& options);

// ---------------------------------------------------------------------------------------------
// Metrics

// Summary of a set of non-negative errors. Empty sets have count 0 and NaN fields.
struct ErrorStats {
  int count = 0;
  double rmse = 0.0;
  double mean = 0.0;
  double median = 0.0;
  double std = 0.0;  // population standard deviation around the mean
  double min = 0.0;
  double max = 0.0;
};

ErrorStats computeStats(std::vector<double> values);

// Relative pose error over one path length, KITTI devkit style: from every rpe_step-th
// matched pose i, the first pose j whose ground-truth distance along the path from i reaches
// length_m; the error is (T_gt_i^-1 T_gt_j)^-1 (T_est_i^-1 T_est_j) on the aligned (and, for
// sim3, scaled) estimate, divided by the nominal length as the devkit does.
struct RpeLength {
  double length_m = 0.0;
  ErrorStats trans_percent;  // 100 * |t_err| / length
  ErrorStats rot_deg_per_m;  // angle(R_err) / length
};

// Scale of one stretch of the trajectory: the Sim(3) scale fitted on that stretch alone.
struct ScaleSegment {
  double start_m = 0.0;  // ground-truth distance along the path
  double end_m = 0.0;
  int poses = 0;
  double scale = 0.0;  // ground-truth metres per estimate unit on this stretch
};

struct PoseError {
  std::int64_t t_ns = 0;            // ground-truth stamp
  double position_error_m = 0.0;    // |p_gt - p_est_aligned|
  double rotation_error_deg = 0.0;  // angle(R_gt^T * R_est_aligned)
  Eigen::Vector3d p_est_aligned = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_gt = Eigen::Vector3d::Zero();
};

struct EvalOptions {
  AssociationOptions association;
  AlignOptions alignment;
  // Fewer matched poses than this is an error (the statistics would mean nothing).
  int min_matches = 10;
  // RPE segment lengths in metres. Empty: 10, 20, 30, 40 and 50 % of the ground-truth path
  // length, rounded to two significant digits, so short indoor flights get segments too
  // (the devkit's 100..800 m fits only long car drives).
  std::vector<double> rpe_lengths_m;
  int rpe_step = 1;  // start a segment at every rpe_step-th matched pose (the devkit uses 10)
  // Length of the stretches for the scale-drift check; 0 = a quarter of the path length.
  double scale_segment_m = 0.0;
};

struct Metrics {
  int estimate_frames = 0;
  int groundtruth_frames = 0;
  int matched = 0;
  std::int64_t max_abs_dt_ns = 0;

  Alignment alignment;

  ErrorStats ate_position_m;
  ErrorStats ate_rotation_deg;
  double path_length_m = 0.0;        // ground truth, over the matched poses
  double ate_percent_of_path = 0.0;  // 100 * ATE RMSE / path length

  std::vector<RpeLength> rpe;    // one entry per requested length that had segments
  ErrorStats rpe_trans_percent;  // over every segment of every length
  ErrorStats rpe_rot_deg_per_m;
  ErrorStats rpe_frame_trans_m;  // between consecutive matched poses
  ErrorStats rpe_frame_rot_deg;

  // Sim(3) scale of the whole matched estimate, whatever the alignment mode: ground-truth
  // metres per estimate unit. 1 for a metric estimate with a perfect scale.
  double sim3_scale = 1.0;
  // 100 * (1 / sim3_scale - 1): how much larger than the truth the estimate is.
  double scale_error_percent = 0.0;
  std::vector<ScaleSegment> scale_segments;
  // 100 * (scale_first / scale_last - 1): how much the estimate's own scale grew from the
  // first to the last stretch (positive = the estimate inflates). NaN with < 2 stretches.
  double scale_drift_percent = 0.0;
  double scale_segment_std_percent = 0.0;  // spread of the stretch scales around their mean

  std::vector<PoseError> errors;  // one per matched pose, in time order
};

// Associates, aligns and scores. The estimate and ground truth are T_w_c of the same camera
// (convert body poses to camera poses before calling).
Result<Metrics> evaluate(const Trajectory& estimate, const Trajectory& groundtruth, const EvalOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Reports

// One paragraph for a terminal.
std::string summary(const Metrics& metrics);

// metrics.json: flat snake_case keys (frames, matched, alignment, scale, ate_*_m,
// path_length_m, ate_percent_of_path, rpe_*), plus per-length RPE and the scale stretches.
Status writeMetricsJson(const Metrics& metrics, const std::string& path);

// errors.csv: one row per matched pose (t, errors, aligned estimate xyz, ground truth xyz).
Status writeErrorsCsv(const Metrics& metrics, const std::string& path);

// A PNG with the top view of the aligned estimate over the ground truth (on the two axes of
// largest extent) and the position and rotation error over time.
Status writePlotPng(const Metrics& metrics, const std::string& path);

// All three into out_dir (created if missing) as metrics.json, errors.csv and plot.png, the
// names flyvo-eval uses. Stops at the first failure and names the file.
Status writeReports(const Metrics& metrics, const std::string& out_dir);

}  // namespace flyvo::eval
