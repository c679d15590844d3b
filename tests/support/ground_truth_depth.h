#pragma once
// The ground-truth depth source of the tracker tests and benchmark: the exact depth of
// terrain_scene.h's flat ground along a flight whose frame k is seen from pose(k) at
// t_ns = k * dt_ns.

#include <cstdint>

#include "flyvo/frontend/tracker.h"
#include "terrain_scene.h"

namespace flyvo::testsupport {

class GroundPlaneDepth : public frontend::DepthSource {
 public:
  using PoseOfFrame = SE3 (*)(int k);
  // distorted: the pixel's bearing through the camera's unprojection (its lens), else pinhole.
  GroundPlaneDepth(const CameraModel& cam, PoseOfFrame pose, std::int64_t dt_ns, bool distorted = false)
      : cam_(cam), pose_(pose), dt_ns_(dt_ns), distorted_(distorted) {}

  bool depthAt(std::int64_t t_ns, const Eigen::Vector2f& px, double* depth_m) const override {
    const SE3 T_w_c = pose_(static_cast<int>(t_ns / dt_ns_));
    *depth_m = distorted_ ? testsupport::rayToGroundDistorted(cam_, T_w_c, px.x(), px.y(), nullptr)
                          : testsupport::rayToGround(cam_, T_w_c, px.x(), px.y(), nullptr);
    return *depth_m > 0.0;
  }

 private:
  CameraModel cam_;
  PoseOfFrame pose_;
  std::int64_t dt_ns_;
  bool distorted_;
};

}  // namespace flyvo::testsupport
