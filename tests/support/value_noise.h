#pragma once
// Value noise for the test scenes' textures: a lattice of values in [0, 1) from the scene's own
// hash, smoothly (smoothstep) interpolated between the four lattice points around (x, y).

#include <cmath>

namespace flyvo::testsupport {

// `lattice(ix, iy)` is the value at an integer lattice point, with Int the scene's index type.
template <class Int, class Lattice>
inline double smoothValueNoise(double x, double y, const Lattice& lattice) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<Int>(fx), iy = static_cast<Int>(fy);
  double tx = x - fx, ty = y - fy;
  tx = tx * tx * (3.0 - 2.0 * tx);
  ty = ty * ty * (3.0 - 2.0 * ty);
  const double a = lattice(ix, iy), b = lattice(ix + 1, iy);
  const double c = lattice(ix, iy + 1), d = lattice(ix + 1, iy + 1);
  const double top = a + (b - a) * tx, bot = c + (d - c) * tx;
  return top + (bot - top) * ty;
}

}  // namespace flyvo::testsupport
