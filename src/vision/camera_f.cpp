#include "flyvo/vision/camera_f.h"

#include <cmath>

namespace flyvo::vision {

CameraF CameraF::fromModel(const CameraModel& cam) {
  CameraF out;
  out.fx = static_cast<float>(cam.fx);
  out.fy = static_cast<float>(cam.fy);
  out.cx = static_cast<float>(cam.cx);
  out.cy = static_cast<float>(cam.cy);
  out.distortion = cam.distortion;
  if (cam.distortion == DistortionModel::kRadTan) {
    out.k1 = static_cast<float>(cam.d[0]);
    out.k2 = static_cast<float>(cam.d[1]);
    out.p1 = static_cast<float>(cam.d[2]);
    out.p2 = static_cast<float>(cam.d[3]);
  }
  out.model = cam;
  return out;
}

CameraF CameraF::atLevel(int level) const {
  CameraF out = *this;
  // In float, in this order, as the pinhole projector before it: pinhole results stay bit for bit.
  const float s = 1.0f / static_cast<float>(1 << level);
  out.fx = fx * s;
  out.fy = fy * s;
  out.cx = (cx + 0.5f) * s - 0.5f;
  out.cy = (cy + 0.5f) * s - 0.5f;
  out.model = model.scaled(1.0 / static_cast<double>(1 << level));
  return out;
}

bool CameraF::projectModel(const Eigen::Vector3f& p_c, Eigen::Vector2f* uv, Eigen::Matrix<float, 2, 3>* J_uv_p) const {
  Eigen::Vector2d uv_d;
  Eigen::Matrix<double, 2, 3> J_d;
  if (!model.project(p_c.cast<double>(), &uv_d, J_uv_p != nullptr ? &J_d : nullptr)) return false;
  *uv = uv_d.cast<float>();
  if (J_uv_p != nullptr) *J_uv_p = J_d.cast<float>();
  return true;
}

bool CameraF::unprojectToPlane(const Eigen::Vector2f& uv, Eigen::Vector3f* p_plane) const {
  if (distortion == DistortionModel::kNone) {
    *p_plane = Eigen::Vector3f((uv.x() - cx) / fx, (uv.y() - cy) / fy, 1.0f);
    return true;
  }
  Eigen::Vector3d f;
  if (!model.unproject(uv.cast<double>(), &f) || !(f.z() > 1e-9)) return false;
  *p_plane = (f / f.z()).cast<float>();
  return true;
}

bool affineWarpCamera(const CameraModel& cam, const Eigen::Vector3d& p_ref, const SE3& T_cur_ref,
                      Eigen::Matrix2d* A_cur_ref) {
  Eigen::Matrix<double, 2, 3> J_ref, J_cur;
  Eigen::Vector2d uv;
  if (!cam.project(p_ref, &uv, &J_ref) || !cam.project(T_cur_ref * p_ref, &uv, &J_cur)) return false;
  // On the plane z = z_ref, d(uv_ref)/d(p_ref.xy) is J_ref's left block; its inverse takes a
  // reference pixel offset to the surface, J_cur R takes the surface to the current image.
  const Eigen::Matrix2d J_ref_xy = J_ref.leftCols<2>();
  const double det = J_ref_xy.determinant();
  if (!(std::abs(det) > 1e-12)) return false;
  *A_cur_ref = (J_cur * T_cur_ref.rotationMatrix()).leftCols<2>() * J_ref_xy.inverse();
  return true;
}

bool affineWarpCamera(const CameraF& cam, const Eigen::Vector3f& p_ref, const Eigen::Matrix3f& R_cur_ref,
                      const Eigen::Vector3f& t_cur_ref, Eigen::Matrix2f* A_cur_ref) {
  Eigen::Matrix<float, 2, 3> J_ref, J_cur;
  Eigen::Vector2f uv;
  if (!cam.projectWithJacobian(p_ref, &uv, &J_ref) ||
      !cam.projectWithJacobian(R_cur_ref * p_ref + t_cur_ref, &uv, &J_cur)) {
    return false;
  }
  // As the double version: the inverse of J_ref's left block takes a reference pixel offset
  // to the plane z = z_ref, J_cur R takes the plane to the current image.
  const Eigen::Matrix2f J_ref_xy = J_ref.leftCols<2>();
  const float det = J_ref_xy.determinant();
  if (!(std::abs(det) > 1e-12f)) return false;
  *A_cur_ref = (J_cur * R_cur_ref).leftCols<2>() * J_ref_xy.inverse();
  return true;
}

}  // namespace flyvo::vision
