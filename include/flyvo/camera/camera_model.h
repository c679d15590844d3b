#pragma once
// Camera projection models: pinhole with no distortion, pinhole + radial-tangential
// (Kalibr `pinhole`/`radtan`, OpenCV's k1 k2 p1 p2), equidistant fisheye (Kalibr
// `equidistant`, OpenCV's cv::fisheye k1..k4), and the field-of-view model of Devernay and
// Faugeras (Kalibr `fov`, SVO's ATAN and DSO's FOV camera, as in TUM monoVO's camera.txt). A plain value type: no
// virtual calls and no allocation in project/unproject, so the tracker can call it per pixel.

#include <Eigen/Core>
#include <array>

#include "flyvo/core/status.h"

namespace flyvo {

enum class DistortionModel { kNone, kRadTan, kEquidistant, kFov };

const char* distortionModelName(DistortionModel model);

struct CameraModel {
  int width = 0;
  int height = 0;
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  DistortionModel distortion = DistortionModel::kNone;
  // kRadTan: k1 k2 p1 p2. kEquidistant: k1 k2 k3 k4. kFov: omega (radians, in (0, pi)), then
  // zeros: r_d = atan(2 r tan(omega / 2)) / omega on the normalised plane. kNone: unused.
  std::array<double, 4> d{};

  // Checks sizes, focal lengths and principal point; the message names what is wrong.
  Status validate() const;

  // Pixel of a point in the camera frame (z forward). Returns false for points behind the
  // camera (z <= 0) or where the distortion model is not invertible. J_uv_p, when given,
  // receives d(uv)/d(p_c).
  bool project(const Eigen::Vector3d& p_c, Eigen::Vector2d* uv, Eigen::Matrix<double, 2, 3>* J_uv_p = nullptr) const;

  // Unit-norm bearing of a pixel, undoing distortion iteratively. Returns false if the
  // iteration does not converge, or the pixel has no preimage in front of the camera (a
  // fisheye's corners beyond 90 degrees, or the folded rim of a strong radtan). Converged
  // means below 1e-12 on the normalised plane: project(bearing) is back within ~1e-9 px.
  bool unproject(const Eigen::Vector2d& uv, Eigen::Vector3d* bearing) const;

  bool isInFrame(const Eigen::Vector2d& uv, double border = 0.0) const {
    return uv.x() >= border && uv.y() >= border && uv.x() < width - border && uv.y() < height - border;
  }

  // The same model for an image scaled by `factor` (0.5 for one pyramid level down).
  // Pixel centres are at integer coordinates, so a pixel u maps to (u + 0.5) * factor - 0.5
  // (what a 2x2 box down-sampling does); width and height are truncated (752 -> 376,
  // 481 -> 240). Distortion coefficients live on the normalised plane and do not change.
  CameraModel scaled(double factor) const;
};

}  // namespace flyvo
