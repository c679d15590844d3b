#pragma once
// A trajectory: camera poses T_w_c stamped with int64 nanoseconds.

#include <cstdint>
#include <vector>

#include "flyvo/geometry/se3.h"

namespace flyvo {

struct StampedPose {
  std::int64_t t_ns = 0;
  SE3 T_w_c;  // camera to world
};

using Trajectory = std::vector<StampedPose>;

}  // namespace flyvo
