#pragma once
// Shared by the KLT tracking (median disparity) and the two-view geometry (parallax, depth).
// Private to flyvo::initializer.

#include <algorithm>
#include <cstddef>
#include <vector>

namespace flyvo::initializer::detail {

// The upper median (no averaging of the middle pair); 0 for no values.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace flyvo::initializer::detail
