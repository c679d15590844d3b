#pragma once
// What the reference kernels and the SIMD ones share: FAST's circle (the reference segment
// test and the SIMD arc table) and the half-sampling of a row range (the SIMD rows' ends).

#include <cstdint>

namespace flyvo::vision::kernels_detail {

// FAST's Bresenham circle of radius 3, clockwise from the top.
inline constexpr int kFastCircleX[16] = {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1};
inline constexpr int kFastCircleY[16] = {-3, -3, -2, -1, 0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3};

// True when the 16-bit circle mask (bit i = circle pixel i) holds 9 contiguous set bits.
constexpr bool hasNineContiguous(std::uint32_t mask16) {
  const std::uint32_t m = mask16 | (mask16 << 16);  // unroll the circle so arcs may wrap
  std::uint32_t run = m & (m >> 1);                 // runs of 2 start here
  run &= run >> 2;                                  // of 4
  run &= run >> 4;                                  // of 8
  return (run & (m >> 8)) != 0;                     // of 9
}

// 2x2 means, rounded, of output pixels x_begin..x_end-1 from source rows r0 and r1.
inline void halfSampleRow(const std::uint8_t* r0, const std::uint8_t* r1, std::uint8_t* d, int x_begin, int x_end) {
  for (int x = x_begin; x < x_end; ++x) {
    const int sum = r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1];
    d[x] = static_cast<std::uint8_t>((sum + 2) >> 2);
  }
}

// The rows of a 2x2 half-sampling, for a SIMD `block(r0, r1, d, x)` that writes the kBlock
// outputs from x. A row narrower than one block goes through halfSampleRow; otherwise the last
// block is moved back to end at w and overlaps the previous one: rewriting a few outputs with
// the same values is cheaper than a scalar tail.
template <int kBlock, class Block>
inline void halfSampleRows(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst,
                           std::ptrdiff_t dst_stride, int w, int h, const Block& block) {
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = src + 2 * y * src_stride;
    const std::uint8_t* r1 = r0 + src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    if (w < kBlock) {
      halfSampleRow(r0, r1, d, 0, w);
      continue;
    }
    for (int x0 = 0; x0 < w; x0 += kBlock) block(r0, r1, d, x0 + kBlock <= w ? x0 : w - kBlock);
  }
}

}  // namespace flyvo::vision::kernels_detail
