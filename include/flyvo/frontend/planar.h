#pragma once
// The planar motion model: a ground robot whose camera looks at flat ground from a known
// height and mount (tracker.motion_model: planar).
//
// The world frame is the ground under the body at the first frame: z up, the ground the plane
// z = 0, the first camera at T_body_cam lifted to camera_height_m. The ground is the map's
// prior: a new keyframe's corners take their depth from the plane at the keyframe's pose
// (the first frame's too, so tracking starts on frame 0 with metric scale), and pose
// refinement can add a prior that holds the camera at its height and its tilt at the mount's
// (motion in x, y and yaw; prior_weight sets how firmly, 0 is off). A new keyframe is taken when the
// ground the camera sees overlaps the nearest keyframe's by less than keyframe_overlap.
//
// Allocation free after configure(); deterministic.

#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/frontend/depth_source.h"
#include "flyvo/frontend/pose_optimizer.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::frontend {

enum class MotionModel : std::uint8_t { kSixDof, kPlanar };
inline constexpr std::array<const char*, 2> kMotionModelNames = {"6dof", "planar"};

struct PlanarConfig {
  // Height of the camera's centre over the ground; 0: T_body_cam's z (the body origin on the
  // ground).
  double camera_height_m = 0.0;
  // Weight of the prior on height and tilt against one reprojected point (both in pixels at
  // the focal length): 0 leaves the pose free in 6 DoF. Off by default: a rover that the
  // ground tilts by a degree tracks better with its tilt free (docs/measurements.md), the
  // ground plane giving the map its scale either way.
  double prior_weight = 0.0;
  // Fraction of the camera's ground footprint inside the nearest keyframe's below which a new
  // keyframe is taken.
  double keyframe_overlap = 0.7;
  // The camera in the body frame (FLU, z up), from the calibration (EuRoC T_BS); not a YAML
  // key. Identity stands for "not given": the camera looks straight down, image top forward.
  SE3 T_body_cam;
};

class PlanarGround final : public DepthSource, public PosePrior {
 public:
  // `cam` is the configured camera (the images' own lens). Inactive unless `on`.
  Status configure(const PlanarConfig& config, bool on, const CameraModel& cam);
  bool active() const { return active_; }
  // The first frame's camera pose in the world (the ground frame).
  const SE3& T_w_c0() const { return T_w_c0_; }
  // The camera pose depthAt() intersects the ground from.
  void setPose(const SE3& T_w_c) { T_w_c_ = T_w_c; }

  bool depthAt(std::int64_t t_ns, const Eigen::Vector2f& px, double* depth_m) const override;
  void addTo(const SE3& T_c_w, Matrix6d* H, Vector6d* b) const override;
  // Fraction of a grid of the image's pixels whose ground point, seen from T_c_w, falls in
  // the image of the keyframe at T_w_kf.
  double groundOverlap(const SE3& T_w_kf, const SE3& T_c_w) const;

 private:
  static constexpr int kGrid = 5;  // groundOverlap's samples a side
  bool active_ = false;
  PlanarConfig config_;
  CameraModel cam_;
  double height_m_ = 0.0;
  double prior_scale_ = 0.0;  // focal length (px)
  Eigen::Vector3d up_c_;      // the ground's normal in the camera frame, at the mount
  SE3 T_w_c0_;
  SE3 T_w_c_;
  std::array<Eigen::Vector3d, kGrid * kGrid> grid_bearings_{};  // unit, camera frame
  int n_grid_ = 0;
};

}  // namespace flyvo::frontend
