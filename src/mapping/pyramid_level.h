#pragma once
// Pixel coordinates between pyramid levels, in double (the convention of
// vision/interpolate.h: pixel centres at integers, level l is 2^l times smaller).

#include <Eigen/Core>

namespace flyvo::mapping {

// Level-0 pixel to level `level`.
inline Eigen::Vector2d toLevel(const Eigen::Vector2d& px0, int level) {
  const double s = 1.0 / static_cast<double>(1 << level);
  return {(px0.x() + 0.5) * s - 0.5, (px0.y() + 0.5) * s - 0.5};
}

// Level-`level` pixel to level 0.
inline Eigen::Vector2d fromLevel(const Eigen::Vector2d& pxl, int level) {
  const double s = static_cast<double>(1 << level);
  return {(pxl.x() + 0.5) * s - 0.5, (pxl.y() + 0.5) * s - 0.5};
}

}  // namespace flyvo::mapping
