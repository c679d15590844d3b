#include <cmath>
#include <string>

#include "flyvo/frontend/planar.h"

namespace flyvo::frontend {

namespace {

// The camera a mount of "not given" stands for: straight down, image top forward.
SE3 downwardMount() {
  Eigen::Matrix3d R_b_c;
  R_b_c << 0.0, -1.0, 0.0,  //
      -1.0, 0.0, 0.0,       //
      0.0, 0.0, -1.0;
  return SE3(R_b_c, Eigen::Vector3d::Zero());
}

bool isIdentity(const SE3& T) {
  return T.translation().norm() < 1e-12 && std::abs(std::abs(T.unitQuaternion().w()) - 1.0) < 1e-12;
}

// Where the ray from the camera at T_w_c along bearing f (camera frame) meets z = 0, as the
// distance along f; false when it points away from the ground.
bool groundHit(const SE3& T_w_c, const Eigen::Vector3d& f, double* s) {
  const Eigen::Vector3d d_w = T_w_c.unitQuaternion() * f;
  const double h = T_w_c.translation().z();
  if (!(d_w.z() < -1e-6) || !(h > 0.0)) return false;
  *s = -h / d_w.z();
  return true;
}

}  // namespace

Status PlanarGround::configure(const PlanarConfig& config, bool on, const CameraModel& cam) {
  active_ = false;
  if (!on) return Status::ok();
  const SE3 T_b_c = isIdentity(config.T_body_cam) ? downwardMount() : config.T_body_cam;
  const double height = config.camera_height_m > 0.0 ? config.camera_height_m : T_b_c.translation().z();
  if (!(height > 0.0)) {
    return {Errc::kInvalid,
            "tracker.planar.camera_height_m: 0 and the calibration's T_body_cam puts the camera at z = " +
                std::to_string(T_b_c.translation().z()) + " m; give the camera's height over the ground (m)"};
  }
  const Eigen::Vector3d axis_b = T_b_c.unitQuaternion() * Eigen::Vector3d::UnitZ();
  if (!(axis_b.z() < -0.2)) {
    return {Errc::kInvalid,
            "tracker.motion_model: planar needs a camera that looks at the ground; the calibration's T_body_cam "
            "points its optical axis " +
                std::to_string(std::acos(std::max(-1.0, std::min(1.0, -axis_b.z()))) * 180.0 / 3.14159265358979) +
                " deg from straight down"};
  }
  config_ = config;
  cam_ = cam;
  height_m_ = height;
  prior_scale_ = cam.fx;
  up_c_ = T_b_c.unitQuaternion().conjugate() * Eigen::Vector3d::UnitZ();
  T_w_c0_ = SE3(T_b_c.unitQuaternion(), Eigen::Vector3d(T_b_c.translation().x(), T_b_c.translation().y(), height));
  T_w_c_ = T_w_c0_;
  n_grid_ = 0;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Eigen::Vector2d px((i + 0.5) * cam.width / kGrid, (j + 0.5) * cam.height / kGrid);
      Eigen::Vector3d f;
      if (cam.unproject(px, &f)) grid_bearings_[static_cast<std::size_t>(n_grid_++)] = f;
    }
  }
  if (n_grid_ == 0) return {Errc::kInvalid, "tracker.motion_model: planar: no pixel of the camera unprojects"};
  active_ = true;
  return Status::ok();
}

bool PlanarGround::depthAt(std::int64_t /*t_ns*/, const Eigen::Vector2f& px, double* depth_m) const {
  Eigen::Vector3d f;
  double s = 0.0;
  if (!cam_.unproject(px.cast<double>(), &f) || !groundHit(T_w_c_, f, &s)) return false;
  *depth_m = s * f.z();
  return *depth_m > 0.0;
}

void PlanarGround::addTo(const SE3& T_c_w, Matrix6d* H, Vector6d* b) const {
  // Residuals in pixels at the focal length: the height error as the image shift it makes at
  // the footprint's edge (about f x dh / h), the tilt error as the shift of the image centre.
  const Eigen::Matrix3d R = T_c_w.rotationMatrix();
  const Eigen::Vector3d c_w = -(R.transpose() * T_c_w.translation());
  const double s_h = prior_scale_ / height_m_;
  const double r_h = s_h * (c_w.z() - height_m_);
  Eigen::Matrix<double, 1, 6> J_h = Eigen::Matrix<double, 1, 6>::Zero();
  J_h.leftCols<3>() = -s_h * R.col(2).transpose();
  const Eigen::Vector3d u = R.col(2);  // the world's up in the camera frame
  const Eigen::Vector3d r_t = prior_scale_ * (u - up_c_);
  Eigen::Matrix<double, 3, 6> J_t = Eigen::Matrix<double, 3, 6>::Zero();
  J_t.rightCols<3>() = -prior_scale_ * hat(u);
  const double w = config_.prior_weight;
  H->noalias() += w * (J_h.transpose() * J_h + J_t.transpose() * J_t);
  b->noalias() -= w * (J_h.transpose() * r_h + J_t.transpose() * r_t);
}

double PlanarGround::groundOverlap(const SE3& T_w_kf, const SE3& T_c_w) const {
  const SE3 T_w_c = T_c_w.inverse();
  const SE3 T_kf_w = T_w_kf.inverse();
  int inside = 0;
  for (int i = 0; i < n_grid_; ++i) {
    const Eigen::Vector3d& f = grid_bearings_[static_cast<std::size_t>(i)];
    double s = 0.0;
    Eigen::Vector2d uv;
    if (groundHit(T_w_c, f, &s) && cam_.project(T_kf_w * (T_w_c * (s * f)), &uv) && cam_.isInFrame(uv)) ++inside;
  }
  return static_cast<double>(inside) / n_grid_;
}

}  // namespace flyvo::frontend
