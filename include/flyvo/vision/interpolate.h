#pragma once
// Bilinear sampling of 8-bit images at sub-pixel positions, and the pixel-coordinate
// convention shared by every flyvo vision stage.
//
// Convention: integer coordinates are pixel centres, (0, 0) is the centre of the top-left
// pixel. Pyramid level l averages 2x2 blocks of level l-1, so a level-0 position u maps to
// (u + 0.5) / 2^l - 0.5 at level l (see levelFromBase / baseFromLevel).

#include <cstdint>

#include "flyvo/core/image.h"

namespace flyvo::vision {

// True when bilinear sampling at (u, v) with a margin of `border` pixels stays inside.
inline bool isInsideForInterpolation(const ImageView8& img, float u, float v, float border = 0.0f) {
  return u >= border && v >= border && u < static_cast<float>(img.width - 1) - border &&
         v < static_cast<float>(img.height - 1) - border;
}

// Bilinear value at (u, v). Precondition: isInsideForInterpolation(img, u, v); the caller
// checks once per patch rather than once per pixel.
inline float interpolateBilinear(const ImageView8& img, float u, float v) {
  const int x = static_cast<int>(u);
  const int y = static_cast<int>(v);
  const float fx = u - static_cast<float>(x);
  const float fy = v - static_cast<float>(y);
  const std::uint8_t* p = img.data + y * img.stride + x;
  const float top = static_cast<float>(p[0]) + fx * static_cast<float>(p[1] - p[0]);
  const float bot = static_cast<float>(p[img.stride]) + fx * static_cast<float>(p[img.stride + 1] - p[img.stride]);
  return top + fy * (bot - top);
}

// Level-l coordinate of a level-0 coordinate, and back (same formula for u and v).
inline float levelFromBase(float u0, int level) {
  const float s = 1.0f / static_cast<float>(1 << level);
  return (u0 + 0.5f) * s - 0.5f;
}
inline float baseFromLevel(float ul, int level) { return (ul + 0.5f) * static_cast<float>(1 << level) - 0.5f; }

}  // namespace flyvo::vision
