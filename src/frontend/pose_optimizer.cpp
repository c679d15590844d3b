#include "flyvo/frontend/pose_optimizer.h"

#include <cmath>

#include <Eigen/Cholesky>

namespace flyvo::frontend {
namespace {

// Pixel of p_c and d(pixel)/d(p_c), the lens distortion included; false behind the camera.
bool projectWithJacobian(const CameraModel& cam, const Eigen::Vector3d& p_c, Eigen::Vector2d* uv,
                         Eigen::Matrix<double, 2, 3>* J) {
  if (p_c.z() <= 1e-9) return false;
  if (cam.distortion != DistortionModel::kNone) return cam.project(p_c, uv, J);
  const double iz = 1.0 / p_c.z();
  *uv = Eigen::Vector2d(cam.fx * p_c.x() * iz + cam.cx, cam.fy * p_c.y() * iz + cam.cy);
  if (J) {
    *J << cam.fx * iz, 0.0, -cam.fx * p_c.x() * iz * iz, 0.0, cam.fy * iz, -cam.fy * p_c.y() * iz * iz;
  }
  return true;
}

}  // namespace

PoseRefineStats optimizePose(const CameraModel& cam, std::span<const PoseObservation> obs,
                             std::span<std::uint8_t> inlier, const PoseRefineConfig& config, SE3* T_c_w,
                             const PosePrior* prior) {
  PoseRefineStats stats;
  SE3 T = *T_c_w;
  for (int it = 0; it < config.iterations; ++it) {
    Matrix6d H = Matrix6d::Zero();
    Vector6d b = Vector6d::Zero();
    double sq = 0.0;
    int n = 0;
    for (const PoseObservation& o : obs) {
      const Eigen::Vector3d p_c = T * o.p_w;
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J_pi;
      if (!projectWithJacobian(cam, p_c, &uv, &J_pi)) continue;
      const Eigen::Vector2d e = o.px - uv;
      const double scale = static_cast<double>(1 << o.level);
      const double en = e.norm() / scale;
      const double w = (en <= config.huber_px ? 1.0 : config.huber_px / en) / (scale * scale);
      if (it == 0) sq += en * en;
      Eigen::Matrix<double, 3, 6> J_p;  // left perturbation: exp(xi) * p_c
      J_p.leftCols<3>().setIdentity();
      J_p.rightCols<3>() = -hat(p_c);
      const Eigen::Matrix<double, 2, 6> J = J_pi * J_p;
      H.noalias() += w * J.transpose() * J;
      b.noalias() += w * J.transpose() * e;
      ++n;
    }
    if (it == 0) stats.rms_px_before = n > 0 ? std::sqrt(sq / n) : 0.0;
    if (n < 3) break;
    if (prior != nullptr) prior->addTo(T, &H, &b);
    const Vector6d xi = H.ldlt().solve(b);
    if (!xi.allFinite()) break;
    T = SE3::exp(xi) * T;
    if (xi.norm() < config.min_update) break;
  }
  double sq = 0.0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const PoseObservation& o = obs[i];
    Eigen::Vector2d uv;
    const bool ok = projectWithJacobian(cam, T * o.p_w, &uv, nullptr);
    const double en = ok ? (o.px - uv).norm() / static_cast<double>(1 << o.level) : 1e9;
    const bool good = en <= config.outlier_px;
    if (i < inlier.size()) inlier[i] = good ? 1 : 0;
    if (good) {
      ++stats.inliers;
      sq += en * en;
    } else {
      ++stats.outliers;
    }
  }
  stats.rms_px_after = stats.inliers > 0 ? std::sqrt(sq / stats.inliers) : 0.0;
  *T_c_w = T;
  return stats;
}

bool refinePoint(const CameraModel& cam, std::span<const PointObservation> obs, int iterations, Eigen::Vector3d* p_w) {
  Eigen::Vector3d p = *p_w;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    double cost = 0.0;
    for (const PointObservation& o : obs) {
      const Eigen::Vector3d p_c = o.T_c_w * p;
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J_pi;
      if (!projectWithJacobian(cam, p_c, &uv, &J_pi)) return false;
      const Eigen::Matrix<double, 2, 3> J = J_pi * o.T_c_w.rotationMatrix();
      const Eigen::Vector2d e = o.px - uv;
      H.noalias() += J.transpose() * J;
      b.noalias() += J.transpose() * e;
      cost += e.squaredNorm();
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(H);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || H.determinant() < 1e-12) return false;
    const Eigen::Vector3d dp = ldlt.solve(b);
    if (!dp.allFinite()) return false;
    // Accept only steps that lower the cost, as a cheap guard against a bad linearisation.
    const Eigen::Vector3d candidate = p + dp;
    double new_cost = 0.0;
    for (const PointObservation& o : obs) {
      Eigen::Vector2d uv;
      if (!projectWithJacobian(cam, o.T_c_w * candidate, &uv, nullptr)) return false;
      new_cost += (o.px - uv).squaredNorm();
    }
    if (new_cost > cost) break;
    p = candidate;
    if (dp.norm() < 1e-10) break;
  }
  *p_w = p;
  return true;
}

}  // namespace flyvo::frontend
