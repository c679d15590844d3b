#pragma once
// Where the tracker takes the depth of a new point from when it does not triangulate it.

#include <cstdint>

#include <Eigen/Core>

namespace flyvo::frontend {

// Depth (metres along the camera z axis) of the scene at a pixel of the frame taken at t_ns.
// The pixel is in the camera's own image (distorted, as given to processFrame).
class DepthSource {
 public:
  virtual ~DepthSource() = default;
  virtual bool depthAt(std::int64_t t_ns, const Eigen::Vector2f& px, double* depth_m) const = 0;
};

}  // namespace flyvo::frontend
