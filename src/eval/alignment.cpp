#include <cmath>
#include <string>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

// Positions of the first n poses as columns.
Eigen::Matrix3Xd positions(const std::vector<SE3>& poses, int n) {
  Eigen::Matrix3Xd P(3, n);
  for (int i = 0; i < n; ++i) P.col(i) = poses[static_cast<std::size_t>(i)].translation();
  return P;
}

Eigen::Vector3d extents(const Eigen::Matrix3Xd& P) {
  const Eigen::Matrix3Xd C = P.colwise() - P.rowwise().mean();
  return Eigen::JacobiSVD<Eigen::Matrix3Xd>(C).singularValues();  // sorted, largest first
}

// The rotation about z closest (least squares) to M: maximises trace(Rz(yaw)^T M).
Eigen::Matrix3d closestYaw(const Eigen::Matrix3d& M) {
  const double yaw = std::atan2(M(1, 0) - M(0, 1), M(0, 0) + M(1, 1));
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Rotation-free spread below this fraction of the largest spread means "on a line": the
// rotation about that line is then not fixed by positions.
constexpr double kCollinearRatio = 1e-6;

Status checkSpread(const Eigen::Matrix3Xd& P, AlignMode mode, const char* what, int n) {
  const Eigen::Vector3d sv = extents(P);
  if (!(sv[0] > 1e-12)) {
    return {Errc::kInvalid, std::string(alignModeName(mode)) + " alignment: all " + std::to_string(n) + " " + what +
                                " positions are the same point; nothing to fit"};
  }
  if (mode != AlignMode::kPosYaw && sv[1] < kCollinearRatio * sv[0]) {
    return {Errc::kInvalid, std::string(alignModeName(mode)) + " alignment: the " + std::to_string(n) + " " + what +
                                " positions lie on a line, so the rotation about it is "
                                "undetermined (use more poses or posyaw)"};
  }
  return Status::ok();
}

}  // namespace

const char* alignModeName(AlignMode mode) {
  switch (mode) {
    case AlignMode::kNone: return "none";
    case AlignMode::kSE3: return "se3";
    case AlignMode::kSim3: return "sim3";
    case AlignMode::kPosYaw: return "posyaw";
  }
  return "unknown";
}

Result<AlignMode> parseAlignMode(std::string_view name) {
  for (AlignMode m : {AlignMode::kNone, AlignMode::kSE3, AlignMode::kSim3, AlignMode::kPosYaw}) {
    if (name == alignModeName(m)) return m;
  }
  return Status(Errc::kInvalid, "unknown alignment '" + std::string(name) + "' (expected sim3, se3, posyaw or none)");
}

Result<Alignment> align(const std::vector<SE3>& T_west_c, const std::vector<SE3>& T_wgt_c,
                        const AlignOptions& options) {
  if (T_west_c.size() != T_wgt_c.size()) {
    return Status(Errc::kInvalid, "alignment: " + std::to_string(T_west_c.size()) + " estimate poses but " +
                                      std::to_string(T_wgt_c.size()) + " ground-truth poses; they must be paired");
  }
  const int total = static_cast<int>(T_west_c.size());
  if (options.first_n < 0) {
    return Status(Errc::kInvalid, "alignment: first_n must be >= 0, got " + std::to_string(options.first_n));
  }
  if (options.first_n > total) {
    return Status(Errc::kInvalid, "alignment: asked to align on the first " + std::to_string(options.first_n) +
                                      " poses but only " + std::to_string(total) + " are matched");
  }
  Alignment out;
  out.mode = options.mode;
  if (options.mode == AlignMode::kNone) return out;

  const int n = options.first_n > 0 ? options.first_n : total;
  const char* mode_name = alignModeName(options.mode);

  if (n == 1) {
    // One pose fixes rotation and translation but not scale.
    if (options.mode == AlignMode::kSim3) {
      return Status(Errc::kInvalid, "sim3 alignment on the first 1 pose cannot fix the scale; use N >= 3");
    }
    Eigen::Matrix3d R = T_wgt_c[0].rotationMatrix() * T_west_c[0].rotationMatrix().transpose();
    if (options.mode == AlignMode::kPosYaw) R = closestYaw(R);
    out.T_gt_est.R_gt_est = R;
    out.T_gt_est.t_gt_est = T_wgt_c[0].translation() - R * T_west_c[0].translation();
    out.poses_used = 1;
    return out;
  }

  const int needed = options.mode == AlignMode::kPosYaw ? 2 : 3;
  if (n < needed) {
    return Status(Errc::kInvalid, std::string(mode_name) + " alignment needs at least " + std::to_string(needed) +
                                      " poses, got " + std::to_string(n));
  }
  const Eigen::Matrix3Xd P_est = positions(T_west_c, n);
  const Eigen::Matrix3Xd P_gt = positions(T_wgt_c, n);
  if (Status s = checkSpread(P_est, options.mode, "estimate", n); !s) return s;
  if (Status s = checkSpread(P_gt, options.mode, "ground-truth", n); !s) return s;

  if (options.mode == AlignMode::kPosYaw) {
    const Eigen::Vector3d mu_est = P_est.rowwise().mean();
    const Eigen::Vector3d mu_gt = P_gt.rowwise().mean();
    // Cross-covariance; only its xy block matters for a rotation about z.
    const Eigen::Matrix3d M = (P_gt.colwise() - mu_gt) * (P_est.colwise() - mu_est).transpose();
    const Eigen::Matrix3d R = closestYaw(M);
    out.T_gt_est.R_gt_est = R;
    out.T_gt_est.t_gt_est = mu_gt - R * mu_est;
  } else {
    const bool with_scale = options.mode == AlignMode::kSim3;
    const Eigen::Matrix4d T = Eigen::umeyama(P_est, P_gt, with_scale);
    const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
    // Without scaling Umeyama's block is a rotation; keep scale exactly 1 rather than the
    // cube root of a determinant that is 1 only to rounding.
    const double s = with_scale ? std::cbrt(sR.determinant()) : 1.0;
    if (!(s > 0.0) || !std::isfinite(s)) {
      return Status(Errc::kInvalid, std::string(mode_name) + " alignment failed: scale " + std::to_string(s) +
                                        " from " + std::to_string(n) + " poses");
    }
    out.T_gt_est.scale = s;
    out.T_gt_est.R_gt_est = sR / s;
    out.T_gt_est.t_gt_est = T.topRightCorner<3, 1>();
  }
  out.poses_used = n;
  return out;
}

}  // namespace flyvo::eval
