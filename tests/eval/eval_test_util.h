#pragma once
// Helpers shared by the eval tests: synthetic trajectories, known transforms, and position
// noise whose RMSE after alignment is known.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "data.h"
#include "flyvo/eval/eval.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"

namespace flyvo::eval::testing {

using testsupport::dataDir;
using testsupport::dataPath;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// A rising helix (radius 5 m, 0.02 m up per pose) sampled every 50 ms, the camera looking
// along the path with a slow roll, so positions span 3-D and orientations vary.
inline Trajectory helix(int n, std::int64_t t0_ns = 1'000'000'000) {
  Trajectory traj(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double a = 0.03 * i;
    const Eigen::Vector3d p(5.0 * std::cos(a), 5.0 * std::sin(a), 0.02 * i);
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(a + kPi / 2, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.2 * std::sin(0.1 * i), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    traj[static_cast<std::size_t>(i)] = {t0_ns + 50'000'000LL * i, SE3(R, p)};
  }
  return traj;
}

inline Sim3Transform makeSim3(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t, double scale) {
  Sim3Transform S;
  S.R_gt_est = expSO3(axis_angle).toRotationMatrix();
  S.t_gt_est = t;
  S.scale = scale;
  return S;
}

// The estimate pose whose image under S is T_w_c: p_est = R^T (p_gt - t) / s.
inline SE3 applyInverse(const Sim3Transform& S, const SE3& T_wgt_c) {
  const Eigen::Matrix3d Rt = S.R_gt_est.transpose();
  return SE3(Eigen::Matrix3d(Rt * T_wgt_c.rotationMatrix()),
             Eigen::Vector3d(Rt * (T_wgt_c.translation() - S.t_gt_est) / S.scale));
}

// Seeded noise of exactly `rmse` metres RMS, with the part an alignment can absorb removed:
// the noise is orthogonal (as one 3n vector) to the first-order motions of the positions under
// translation, rotation and (with_scale) scaling. To first order the best alignment of
// p + noise onto p is then the identity and the ATE RMSE equals `rmse`; the second-order
// remainder is of relative size rmse^2 / spread^2.
inline std::vector<Eigen::Vector3d> alignmentFreeNoise(const std::vector<Eigen::Vector3d>& p, double rmse,
                                                       bool with_scale, std::uint32_t seed) {
  const int n = static_cast<int>(p.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : p) mean += q;
  mean /= n;
  const int k = with_scale ? 7 : 6;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(3 * n, k);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d c = p[static_cast<std::size_t>(i)] - mean;
    B.block<3, 3>(3 * i, 0) = Eigen::Matrix3d::Identity();
    B.block<3, 3>(3 * i, 3) = -hat(c);  // d/dw (w x c) = -[c]x
    if (with_scale) B.block<3, 1>(3 * i, 6) = c;
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd v(3 * n);
  for (int i = 0; i < 3 * n; ++i) v[i] = normal(rng);
  v -= B * B.colPivHouseholderQr().solve(v);
  v *= rmse / std::sqrt(v.squaredNorm() / n);
  std::vector<Eigen::Vector3d> out(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(i)] = v.segment<3>(3 * i);
  return out;
}

inline double rotationAngle(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(Eigen::Quaterniond(R).normalized()).angle();
}

}  // namespace flyvo::eval::testing
