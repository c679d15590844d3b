#pragma once
// What the SSE2 and NEON kernels share beyond the four-lane float code (kernels_simd4.inc):
// the FAST segment test's lane layout and arc table, and the bilinear taps' loads.

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "flyvo/vision/kernels.h"
#include "kernels_shared.h"

namespace flyvo::vision::kernels_detail {
// The SIMD segment test loads 8 pixels (x - 3 .. x + 4) of each circle row and keeps, in the
// low half, rows -3, -2, -1 where they cross the circle (lanes 0..6 = dx -3..3) plus (3, 0)
// in lane 7; in the high half rows 3, 2, 1 the same way plus (-3, 0) in lane 7. Lane k holds
// circle pixel kFastLaneCircle[k]: the top arc in order, the bottom one mirrored.
inline constexpr int kFastLaneCircle[16] = {13, 14, 15, 0, 1, 2, 3, 4, 11, 10, 9, 8, 7, 6, 5, 12};

// One bit per 16-bit lane mask: whether its circle pixels hold a 9-arc. 8 KB, built by the
// compiler, so the test needs no reordering of the lanes into circle order.
struct NineArcTable {
  std::uint64_t bits[1024] = {};
  bool has(unsigned lane_mask) const { return ((bits[lane_mask >> 6] >> (lane_mask & 63u)) & 1u) != 0; }
};
constexpr NineArcTable makeNineArcTable() {
  NineArcTable t;
  for (std::uint32_t m = 0; m < 65536; ++m) {
    std::uint32_t circle = 0;
    for (int k = 0; k < 16; ++k) circle |= ((m >> k) & 1u) << kFastLaneCircle[k];
    if (hasNineContiguous(circle)) t.bits[m >> 6] |= std::uint64_t{1} << (m & 63u);
  }
  return t;
}
inline constexpr NineArcTable kNineArc = makeNineArcTable();

// The horizontal tap pairs of four bilinear samples with top-left pixels (xs[i], ys[i]):
// pairs[i] = row ys[i], pairs[4 + i] = the row below. Neither SSE2 nor NEON gathers bytes;
// two 16-bit loads a sample are half the loads of byte-wise taps, and the vector unit splits
// the bytes.
inline void loadTapPairs4(const std::uint8_t* data, std::ptrdiff_t stride, const std::int32_t* xs,
                          const std::int32_t* ys, std::uint16_t* pairs) {
  for (int i = 0; i < 4; ++i) {
    const std::uint8_t* p = data + ys[i] * stride + xs[i];
    std::memcpy(pairs + i, p, 2);
    std::memcpy(pairs + 4 + i, p + stride, 2);
  }
}

// The columns [i, n) that a SIMD FAST pretest leaves, by the scalar pretest: appends their
// indices to out[k...] and returns the new count.
inline int fastPretestTail(const std::uint8_t* centre, std::ptrdiff_t stride, int i, int n, int threshold,
                           std::int32_t* out, int k) {
  if (i >= n) return k;
  const int m = scalar::fastPretest(centre + i, stride, n - i, threshold, out + k);
  for (int j = 0; j < m; ++j) out[k + j] += i;
  return k + m;
}
}  // namespace flyvo::vision::kernels_detail
