#pragma once
// A float pinhole projector for the per-pixel hot loops, with the pyramid-level scaling of
// interpolate.h. It ignores lens distortion: the stages that use it work on undistorted
// (or distortion-free) images; CameraModel::project is the general path.

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"

namespace flyvo::vision {

struct PinholeF {
  float fx = 1.0f;
  float fy = 1.0f;
  float cx = 0.0f;
  float cy = 0.0f;

  static PinholeF fromModel(const CameraModel& cam) {
    return {static_cast<float>(cam.fx), static_cast<float>(cam.fy), static_cast<float>(cam.cx),
            static_cast<float>(cam.cy)};
  }
  // The projector of pyramid level `level`: u_l = (u_0 + 0.5) / 2^l - 0.5.
  PinholeF atLevel(int level) const {
    const float s = 1.0f / static_cast<float>(1 << level);
    return {fx * s, fy * s, (cx + 0.5f) * s - 0.5f, (cy + 0.5f) * s - 0.5f};
  }
  Eigen::Vector2f project(const Eigen::Vector3f& p_c) const {
    const float iz = 1.0f / p_c.z();
    return {fx * p_c.x() * iz + cx, fy * p_c.y() * iz + cy};
  }
  // Point on the z = 1 plane through a pixel.
  Eigen::Vector3f unprojectToPlane(const Eigen::Vector2f& uv) const {
    return {(uv.x() - cx) / fx, (uv.y() - cy) / fy, 1.0f};
  }
};

}  // namespace flyvo::vision
