#pragma once
// A float camera projector for the per-patch hot loops (sparse image alignment), with the
// pyramid-level scaling of interpolate.h, that goes through the real camera model: the front
// end tracks on the raw, distorted image, as rpg_svo does, instead of resampling every frame.
//
// Pinhole cameras take the closed form, the same float operations in the same order as the
// pinhole-only projector this replaced, so their results do not change by a bit. Radial-tangential lenses (EuRoC, UZH,
// the synthetic flights) are distorted in float inline; the other models (equidistant, FOV) go through CameraModel in
// double. Unprojection is CameraModel's (Newton in double): the hot loops only project, and the few unprojections per
// feature are not worth a table.

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::vision {

struct CameraF {
  float fx = 1.0f;
  float fy = 1.0f;
  float cx = 0.0f;
  float cy = 0.0f;
  DistortionModel distortion = DistortionModel::kNone;
  float k1 = 0.0f, k2 = 0.0f, p1 = 0.0f, p2 = 0.0f;  // kRadTan
  CameraModel model;                                 // the same camera at this level, in double

  static CameraF fromModel(const CameraModel& cam);
  // The projector of pyramid level `level`: u_l = (u_0 + 0.5) / 2^l - 0.5.
  CameraF atLevel(int level) const;

  bool distorted() const { return distortion != DistortionModel::kNone; }

  // Pixel of p_c; false behind the camera or where the lens model folds over.
  bool project(const Eigen::Vector3f& p_c, Eigen::Vector2f* uv) const {
    if (!(p_c.z() > 0.0f)) return false;
    if (distortion == DistortionModel::kNone) {
      const float iz = 1.0f / p_c.z();
      *uv = Eigen::Vector2f(fx * p_c.x() * iz + cx, fy * p_c.y() * iz + cy);
      return true;
    }
    return distortion == DistortionModel::kRadTan ? projectRadTan(p_c, uv, nullptr) : projectModel(p_c, uv, nullptr);
  }

  // As project(), with J_uv_p = d(uv)/d(p_c): the perspective division, the distortion and
  // the intrinsics by the chain rule.
  bool projectWithJacobian(const Eigen::Vector3f& p_c, Eigen::Vector2f* uv, Eigen::Matrix<float, 2, 3>* J_uv_p) const {
    if (!(p_c.z() > 0.0f)) return false;
    if (distortion == DistortionModel::kNone) {
      const float iz = 1.0f / p_c.z();
      *uv = Eigen::Vector2f(fx * p_c.x() * iz + cx, fy * p_c.y() * iz + cy);
      *J_uv_p << fx * iz, 0.0f, -fx * p_c.x() * iz * iz, 0.0f, fy * iz, -fy * p_c.y() * iz * iz;
      return true;
    }
    return distortion == DistortionModel::kRadTan ? projectRadTan(p_c, uv, J_uv_p) : projectModel(p_c, uv, J_uv_p);
  }

  // Point on the z = 1 plane seen at uv (distortion undone); false where there is none.
  bool unprojectToPlane(const Eigen::Vector2f& uv, Eigen::Vector3f* p_plane) const;

 private:
  // CameraModel's radtan in float, inline: sparse alignment projects every patch every iteration.
  bool projectRadTan(const Eigen::Vector3f& p_c, Eigen::Vector2f* uv, Eigen::Matrix<float, 2, 3>* J_uv_p) const {
    const float iz = 1.0f / p_c.z();
    const float x = p_c.x() * iz;
    const float y = p_c.y() * iz;
    const float x2 = x * x, y2 = y * y, xy = x * y;
    const float r2 = x2 + y2;
    const float radial = 1.0f + r2 * (k1 + k2 * r2);
    const float dradial_dr2 = k1 + 2.0f * k2 * r2;
    const float off = 2.0f * xy * dradial_dr2 + 2.0f * p1 * x + 2.0f * p2 * y;
    const float j00 = radial + 2.0f * x2 * dradial_dr2 + 2.0f * p1 * y + 6.0f * p2 * x;
    const float j11 = radial + 2.0f * y2 * dradial_dr2 + 6.0f * p1 * y + 2.0f * p2 * x;
    // Beyond the fold several directions share a pixel: refused, as CameraModel::project does.
    if (!(radial > 0.0f) || !(j00 * j11 - off * off > 0.0f)) return false;
    const float xd = x * radial + 2.0f * p1 * xy + p2 * (r2 + 2.0f * x2);
    const float yd = y * radial + p1 * (r2 + 2.0f * y2) + 2.0f * p2 * xy;
    *uv = Eigen::Vector2f(fx * xd + cx, fy * yd + cy);
    if (J_uv_p != nullptr) {
      // d(uv)/d(x, y) = K_2x2 J_d; d(x, y)/d(p_c) = [iz 0 -x iz; 0 iz -y iz].
      const float a00 = fx * j00 * iz, a01 = fx * off * iz;
      const float a10 = fy * off * iz, a11 = fy * j11 * iz;
      *J_uv_p << a00, a01, -(a00 * x + a01 * y), a10, a11, -(a10 * x + a11 * y);
    }
    return true;
  }
  // Any model, through CameraModel in double.
  bool projectModel(const Eigen::Vector3f& p_c, Eigen::Vector2f* uv, Eigen::Matrix<float, 2, 3>* J_uv_p) const;
};

// True when p_c falls `border` pixels inside the image of a pinhole camera with cam's
// intrinsics: the field of view a resampled (undistorted) image of the same size covers.
// Beyond it lies the rim that only the raw image of a barrel-distorted lens sees.
inline bool inPinholeField(const CameraModel& cam, const Eigen::Vector3d& p_c, double border) {
  if (!(p_c.z() > 0.0)) return false;
  return cam.isInFrame(Eigen::Vector2d(cam.fx * p_c.x() / p_c.z() + cam.cx, cam.fy * p_c.y() / p_c.z() + cam.cy),
                       border);
}

// The local affine map A_cur_ref (level-0 pixel offsets in the reference image to level-0
// pixel offsets in the current image) of a fronto-parallel patch through the reference-frame
// point p_ref, through the full camera model: the derivative of the current pixel by the
// reference pixel at fixed reference depth, by the chain rule (rpg_svo's getWarpMatrixAffine
// takes finite differences of the same map). False when p_ref is behind either camera.
bool affineWarpCamera(const CameraModel& cam, const Eigen::Vector3d& p_ref, const SE3& T_cur_ref,
                      Eigen::Matrix2d* A_cur_ref);
// The same in float through CameraF (level 0), with R_cur_ref, t_cur_ref of T_cur_ref: for
// the tracker's per-candidate warp, where the warp only shapes an 8x8 patch.
bool affineWarpCamera(const CameraF& cam, const Eigen::Vector3f& p_ref, const Eigen::Matrix3f& R_cur_ref,
                      const Eigen::Vector3f& t_cur_ref, Eigen::Matrix2f* A_cur_ref);

}  // namespace flyvo::vision
