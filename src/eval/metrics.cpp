#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include <Eigen/Geometry>

#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

double angleDeg(const Eigen::Quaterniond& q) {
  // 2 atan2(|v|, |w|) stays accurate for tiny angles, unlike acos of the trace.
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w())) * kRadToDeg;
}

// x rounded to two significant digits (12.34 -> 12, 0.1234 -> 0.12).
double roundTwoDigits(double x) {
  if (!(x > 0.0)) return x;
  const double p = std::pow(10.0, std::floor(std::log10(x)) - 1.0);
  return std::round(x / p) * p;
}

// Sim(3) scale that best maps the estimate positions onto the ground truth (Umeyama), or NaN
// when the estimate does not move. Collinear points still fix the scale.
double sim3Scale(const Eigen::Matrix3Xd& P_est, const Eigen::Matrix3Xd& P_gt) {
  if (P_est.cols() < 2) return kNaN;
  const Eigen::Matrix3Xd C = P_est.colwise() - P_est.rowwise().mean();
  if (!(C.squaredNorm() > 1e-24)) return kNaN;
  const Eigen::Matrix4d T = Eigen::umeyama(P_est, P_gt, true);
  return std::cbrt(T.topLeftCorner<3, 3>().determinant());
}

}  // namespace

ErrorStats computeStats(std::vector<double> values) {
  ErrorStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) {
    s.rmse = s.mean = s.median = s.std = s.min = s.max = kNaN;
    return s;
  }
  std::sort(values.begin(), values.end());
  const double n = static_cast<double>(values.size());
  double sum = 0.0;
  double sum_sq = 0.0;
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  double var = 0.0;
  for (double v : values) var += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(var / n);
  const std::size_t mid = values.size() / 2;
  s.median = values.size() % 2 == 1 ? values[mid] : 0.5 * (values[mid - 1] + values[mid]);
  s.min = values.front();
  s.max = values.back();
  return s;
}

namespace {

Status checkOptions(const EvalOptions& options) {
  if (options.min_matches < 2) {
    return Status(Errc::kInvalid, "min_matches must be >= 2, got " + std::to_string(options.min_matches));
  }
  if (options.rpe_step < 1) {
    return Status(Errc::kInvalid, "rpe_step must be >= 1, got " + std::to_string(options.rpe_step));
  }
  for (double len : options.rpe_lengths_m) {
    if (!(len > 0.0) || !std::isfinite(len)) {
      return Status(Errc::kInvalid, "RPE lengths must be positive metres, got " + std::to_string(len));
    }
  }
  if (!(options.scale_segment_m >= 0.0) || !std::isfinite(options.scale_segment_m)) {
    return Status(Errc::kInvalid, "scale_segment_m must be >= 0, got " + std::to_string(options.scale_segment_m));
  }
  return Status::ok();
}

// The associated poses, in matching order; the times are the ground truth's.
struct MatchedPoses {
  std::vector<SE3> est;
  std::vector<SE3> gt;
  std::vector<std::int64_t> t_ns;
};

MatchedPoses matchedPoses(const Trajectory& estimate, const Trajectory& groundtruth,
                          const std::vector<MatchedPair>& pairs) {
  const std::size_t n = pairs.size();
  MatchedPoses p{std::vector<SE3>(n), std::vector<SE3>(n), std::vector<std::int64_t>(n)};
  for (std::size_t k = 0; k < n; ++k) {
    p.est[k] = estimate[static_cast<std::size_t>(pairs[k].est_index)].T_w_c;
    p.gt[k] = groundtruth[static_cast<std::size_t>(pairs[k].gt_index)].T_w_c;
    p.t_ns[k] = groundtruth[static_cast<std::size_t>(pairs[k].gt_index)].t_ns;
  }
  return p;
}

// Absolute errors; returns the distance travelled along the ground truth at each pose.
std::vector<double> addAbsoluteErrors(const MatchedPoses& p, const std::vector<SE3>& aligned, Metrics& m) {
  const std::vector<SE3>& gt = p.gt;
  std::vector<double> dist(aligned.size(), 0.0);
  std::vector<double> pos_err(aligned.size());
  std::vector<double> rot_err(aligned.size());
  m.errors.resize(aligned.size());
  for (std::size_t k = 0; k < aligned.size(); ++k) {
    if (k > 0) dist[k] = dist[k - 1] + (gt[k].translation() - gt[k - 1].translation()).norm();
    PoseError& e = m.errors[k];
    e.t_ns = p.t_ns[k];
    e.p_gt = gt[k].translation();
    e.p_est_aligned = aligned[k].translation();
    e.position_error_m = (e.p_gt - e.p_est_aligned).norm();
    e.rotation_error_deg = angleDeg(gt[k].unitQuaternion().conjugate() * aligned[k].unitQuaternion());
    pos_err[k] = e.position_error_m;
    rot_err[k] = e.rotation_error_deg;
  }
  m.ate_position_m = computeStats(pos_err);
  m.ate_rotation_deg = computeStats(rot_err);
  m.path_length_m = dist.back();
  m.ate_percent_of_path = m.path_length_m > 0.0 ? 100.0 * m.ate_position_m.rmse / m.path_length_m : kNaN;
  return dist;
}

// Relative error over path lengths, then frame to frame.
void addRelativeErrors(const std::vector<SE3>& gt, const std::vector<SE3>& aligned, const std::vector<double>& dist,
                       const EvalOptions& options, Metrics& m) {
  std::vector<double> lengths = options.rpe_lengths_m;
  if (lengths.empty() && m.path_length_m > 0.0) {
    for (double f : {0.1, 0.2, 0.3, 0.4, 0.5}) lengths.push_back(roundTwoDigits(f * m.path_length_m));
    lengths.erase(std::unique(lengths.begin(), lengths.end()), lengths.end());
  }
  std::vector<double> all_trans;
  std::vector<double> all_rot;
  for (double len : lengths) {
    std::vector<double> trans;
    std::vector<double> rot;
    std::size_t j = 0;
    for (std::size_t i = 0; i < aligned.size(); i += static_cast<std::size_t>(options.rpe_step)) {
      j = std::max(j, i);
      while (j < aligned.size() && dist[j] - dist[i] < len) ++j;
      if (j >= aligned.size()) break;  // later starts cannot reach the length either
      const SE3 err = (gt[i].inverse() * gt[j]).inverse() * (aligned[i].inverse() * aligned[j]);
      trans.push_back(100.0 * err.translation().norm() / len);
      rot.push_back(angleDeg(err.unitQuaternion()) / len);
    }
    if (trans.empty()) continue;
    all_trans.insert(all_trans.end(), trans.begin(), trans.end());
    all_rot.insert(all_rot.end(), rot.begin(), rot.end());
    m.rpe.push_back({len, computeStats(std::move(trans)), computeStats(std::move(rot))});
  }
  m.rpe_trans_percent = computeStats(std::move(all_trans));
  m.rpe_rot_deg_per_m = computeStats(std::move(all_rot));

  std::vector<double> frame_trans;
  std::vector<double> frame_rot;
  for (std::size_t k = 1; k < aligned.size(); ++k) {
    const SE3 err = (gt[k - 1].inverse() * gt[k]).inverse() * (aligned[k - 1].inverse() * aligned[k]);
    frame_trans.push_back(err.translation().norm());
    frame_rot.push_back(angleDeg(err.unitQuaternion()));
  }
  m.rpe_frame_trans_m = computeStats(std::move(frame_trans));
  m.rpe_frame_rot_deg = computeStats(std::move(frame_rot));
}

// Scale over equal stretches of the ground-truth path, and the drift between the first and
// the last.
void addScaleSegments(const Eigen::Matrix3Xd& P_est, const Eigen::Matrix3Xd& P_gt, const std::vector<double>& dist,
                      const EvalOptions& options, Metrics& m) {
  const int n = static_cast<int>(P_est.cols());
  const double wanted = options.scale_segment_m > 0.0 ? options.scale_segment_m : 0.25 * m.path_length_m;
  // Equal stretches, so the last one is not a short leftover with a noisy scale.
  const int count = std::max(1, static_cast<int>(std::lround(m.path_length_m / wanted)));
  const double seg = m.path_length_m / count;
  const double eps = 1e-9 * m.path_length_m;
  for (int s = 0; s < count; ++s) {
    const double start = s * seg;
    const double end = s + 1 == count ? m.path_length_m : (s + 1) * seg;
    std::vector<int> idx;
    for (int i = 0; i < n; ++i) {
      const double d = dist[static_cast<std::size_t>(i)];
      if (d >= start - eps && d <= end + eps) idx.push_back(i);
    }
    if (idx.size() < 3) continue;
    Eigen::Matrix3Xd A(3, static_cast<Eigen::Index>(idx.size()));
    Eigen::Matrix3Xd B(3, static_cast<Eigen::Index>(idx.size()));
    for (std::size_t c = 0; c < idx.size(); ++c) {
      A.col(static_cast<Eigen::Index>(c)) = P_est.col(idx[c]);
      B.col(static_cast<Eigen::Index>(c)) = P_gt.col(idx[c]);
    }
    const double scale = sim3Scale(A, B);
    if (!std::isfinite(scale)) continue;
    m.scale_segments.push_back({start, end, static_cast<int>(idx.size()), scale});
  }
  if (m.scale_segments.size() >= 2) {
    m.scale_drift_percent = 100.0 * (m.scale_segments.front().scale / m.scale_segments.back().scale - 1.0);
  }
  if (!m.scale_segments.empty()) {
    std::vector<double> scales;
    for (const ScaleSegment& s : m.scale_segments) scales.push_back(s.scale);
    const ErrorStats st = computeStats(scales);
    m.scale_segment_std_percent = 100.0 * st.std / st.mean;
  }
}

// Scale: over the whole trajectory, then per stretch.
void addScaleErrors(const MatchedPoses& p, const std::vector<double>& dist, const EvalOptions& options, Metrics& m) {
  const int n = static_cast<int>(p.est.size());
  Eigen::Matrix3Xd P_est(3, n);
  Eigen::Matrix3Xd P_gt(3, n);
  for (int i = 0; i < n; ++i) {
    P_est.col(i) = p.est[static_cast<std::size_t>(i)].translation();
    P_gt.col(i) = p.gt[static_cast<std::size_t>(i)].translation();
  }
  m.sim3_scale = sim3Scale(P_est, P_gt);
  m.scale_error_percent = 100.0 * (1.0 / m.sim3_scale - 1.0);

  m.scale_drift_percent = kNaN;
  m.scale_segment_std_percent = kNaN;
  if (m.path_length_m > 0.0) addScaleSegments(P_est, P_gt, dist, options, m);
}

}  // namespace

Result<Metrics> evaluate(const Trajectory& estimate, const Trajectory& groundtruth, const EvalOptions& options) {
  if (Status s = checkOptions(options); !s) return s;

  Result<Association> assoc = associate(estimate, groundtruth, options.association);
  if (!assoc) return assoc.status();
  const std::vector<MatchedPair>& pairs = assoc->pairs;
  const int n = static_cast<int>(pairs.size());
  if (n < options.min_matches) {
    return Status(Errc::kInvalid, "too few matches: " + std::to_string(n) + " of " + std::to_string(estimate.size()) +
                                      " estimate poses have a ground-truth pose "
                                      "within " +
                                      std::to_string(options.association.max_dt_ns) + " ns (need " +
                                      std::to_string(options.min_matches) + ")");
  }

  Metrics m;
  m.estimate_frames = static_cast<int>(estimate.size());
  m.groundtruth_frames = static_cast<int>(groundtruth.size());
  m.matched = n;
  m.max_abs_dt_ns = assoc->max_abs_dt_ns;

  const MatchedPoses poses = matchedPoses(estimate, groundtruth, pairs);
  Result<Alignment> alignment = align(poses.est, poses.gt, options.alignment);
  if (!alignment) return alignment.status();
  m.alignment = *alignment;
  const Sim3Transform& S = m.alignment.T_gt_est;

  std::vector<SE3> aligned(static_cast<std::size_t>(n));
  for (std::size_t k = 0; k < aligned.size(); ++k) aligned[k] = S.apply(poses.est[k]);

  const std::vector<double> dist = addAbsoluteErrors(poses, aligned, m);
  addRelativeErrors(poses.gt, aligned, dist, options, m);
  addScaleErrors(poses, dist, options, m);
  return m;
}

}  // namespace flyvo::eval
