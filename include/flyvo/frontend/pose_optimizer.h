#pragma once
// Pose and structure refinement (SVO stage 3): motion-only Gauss-Newton on the camera pose
// with a Huber weight on the pixel reprojection error, then outlier rejection; and a small
// Gauss-Newton that refines one 3-D point from its observations. Pixels are in the camera's
// own (distorted) image: the errors and Jacobians go through CameraModel's projection.
// No allocation: the caller passes the observation arrays.

#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::frontend {

struct PoseObservation {
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // measured level-0 pixel
  int level = 0;                                 // measurement noise grows with the level it was found at
};

struct PoseRefineConfig {
  int iterations = 10;
  double huber_px = 1.5;    // Huber threshold at level 0, pixels (scaled by 2^level)
  double outlier_px = 2.5;  // final error above which an observation is an outlier
  double min_update = 1e-7;
};

struct PoseRefineStats {
  int inliers = 0;
  int outliers = 0;
  double rms_px_before = 0.0;
  double rms_px_after = 0.0;  // over inliers
};

// A prior on the pose (e.g. the planar model's): adds its Gauss-Newton terms at T_c_w, in the
// optimiser's left perturbation exp(xi) * T_c_w, xi = (translation, rotation).
class PosePrior {
 public:
  virtual ~PosePrior() = default;
  virtual void addTo(const SE3& T_c_w, Matrix6d* H, Vector6d* b) const = 0;
};

// Refines T_c_w (world to camera) in place. inlier[i] is set to 1 or 0 for every observation.
PoseRefineStats optimizePose(const CameraModel& cam, std::span<const PoseObservation> obs,
                             std::span<std::uint8_t> inlier, const PoseRefineConfig& config, SE3* T_c_w,
                             const PosePrior* prior = nullptr);

struct PointObservation {
  SE3 T_c_w;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // level-0 pixel
};

// Gauss-Newton on p_w over its observations (at least 2 for a meaningful update). Returns
// false, leaving p_w unchanged, if the normal equations are singular or a point goes
// behind a camera.
bool refinePoint(const CameraModel& cam, std::span<const PointObservation> obs, int iterations, Eigen::Vector3d* p_w);

}  // namespace flyvo::frontend
