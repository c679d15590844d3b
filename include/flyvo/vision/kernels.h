#pragma once
// The hot per-pixel kernels of the direct stages, each as a portable scalar reference
// (namespace scalar) and a SIMD version (SSE2 on x86-64, NEON on aarch64, the scalar one
// elsewhere) chosen at compile time. The agreement tests in tests/vision compare the two:
// integer kernels must agree exactly, float kernels within a stated tolerance (the SIMD
// versions sum in four lanes, so their rounding differs from a sequential sum).
// No kernel allocates; every buffer belongs to the caller.

#include <cstddef>
#include <cstdint>

namespace flyvo::vision {

// Name of the compiled-in SIMD path: "sse2", "neon" or "scalar".
const char* simdPathName();

// Integer sums of an 8x8 window against an 8x8 template (row-major, 8 bytes a row):
// the terms of the zero-mean SSD, exact.
struct PatchSums8 {
  std::int32_t sum = 0;    // sum of window pixels
  std::int32_t sumsq = 0;  // sum of squared window pixels
  std::int32_t cross = 0;  // sum of window * template
};

// Residual moments of an n x n bilinear match against a template with gain and bias:
// r_k = sample_k - gain * tmpl_k - bias, and the sums the Gauss-Newton step needs.
struct AlignMoments {
  float e2 = 0.0f;   // sum r^2
  float gx = 0.0f;   // sum r * gx
  float gy = 0.0f;   // sum r * gy
  float t = 0.0f;    // sum r * tmpl
  float one = 0.0f;  // sum r
};

// Sums of the 1-D alignment along one direction (the depth filter's sub-pixel step on the
// epipolar line): r_k = sample_k - tmpl_k - bias over an 8x8 axis-aligned bilinear patch.
struct AlignMoments1D {
  float g = 0.0f;    // sum r * grad
  float one = 0.0f;  // sum r
};

// g_k = gx_k * dx + gy_k * dy: a template gradient projected on a direction, with the sums
// of the 1-D Hessian [[sum g^2, sum g], [sum g, n]].
struct DirectionalGradient {
  float gg = 0.0f;  // sum g^2
  float g = 0.0f;   // sum g
};

// Bilinear weights of a sub-pixel offset (fx, fy) in [0, 1): the four taps of every sample
// of an axis-aligned patch.
struct BilinearWeights {
  float w00 = 1.0f, w01 = 0.0f, w10 = 0.0f, w11 = 0.0f;
  static BilinearWeights of(float fx, float fy) {
    return {(1.0f - fx) * (1.0f - fy), fx * (1.0f - fy), (1.0f - fx) * fy, fx * fy};
  }
};

// An affinely warped sampling grid: sample (r, c) of a patch sits at
// (u0 + c * du_x + r * dv_x, v0 + c * du_y + r * dv_y), pixel-centre convention.
struct AffineGrid {
  float u0 = 0.0f, v0 = 0.0f;
  float du_x = 1.0f, du_y = 0.0f;  // one step along a patch row
  float dv_x = 0.0f, dv_y = 1.0f;  // one step down a patch column
};

// Fixed-point bilinear remap (the undistortion's per-pixel loop): output i reads the 2x2 block
// of src whose top-left pixel is (xy[2i], xy[2i+1]), with 10-bit fractions fx[i], fy[i] in
// [0, 1024]: top = p00 (1024 - fx) + p01 fx, bot = p10 (1024 - fx) + p11 fx, and
// dst[i] = (top (1024 - fy) + bot fy + 2^19) >> 20. Exact integer arithmetic, so every path
// gives the same bytes.
inline constexpr int kRemapOne = 1024;

// Integer structure-tensor sums of an 8x8 window (top-left pixel given) with central
// differences dx = p[x + 1] - p[x - 1], dy = p[x + stride] - p[x - stride]: exact, so a
// float score computed from them does not depend on the order of summation. Reads one pixel
// beyond the window on every side.
struct GradientSums8 {
  std::int32_t xx = 0;  // sum dx^2
  std::int32_t xy = 0;  // sum dx dy
  std::int32_t yy = 0;  // sum dy^2
};

// Sums of the four 8x8 windows of a 9x9 block at offsets (a, b) in {0, 1}^2 (rows, columns),
// index 2a + b: plain, and weighted by an 8x8 w (row-major). The bilinear 8x8 patch at
// fraction (fx, fy) of the top-left pixel blends these windows by (1 - fx)(1 - fy),
// fx (1 - fy), (1 - fx) fy and fx fy, so its sums against w follow at any fraction of the
// cell: sub-pixel iterations that stay on one integer cell read its pixels once.
struct BlockSums8 {
  float weighted[4] = {};
  float plain[4] = {};  // integers, exact in float
};

namespace scalar {

void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst);

// dst (w x h, dst_stride) = rounded mean of each 2x2 block of src: (a + b + c + d + 2) >> 2.
void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h);

PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl);

// out[r * width + c] = w00 p[c] + w01 p[c + 1] + w10 q[c] + w11 q[c + 1], p = row r of the
// image from top_left, q the row below. Reads (width + 1) x (height + 1) pixels.
void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width,
                    int height, float* out);

// Bilinear n x n sample (as sampleBilinear) fused with the moments against tmpl/gx/gy.
AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias);

// out[r * size + c] = bilinear value at grid sample (r, c), as interpolateBilinear computes
// it. Precondition: every sample is inside the image for interpolation.
void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out);

GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride);

// FAST-9's compass pretest on n consecutive pixels of a row starting at centre: a pixel
// passes when two neighbouring compass pixels at radius 3 (up and right, right and down,
// down and left, or left and up) are both brighter than centre + threshold or both darker
// than centre - threshold. Any arc of 9 contiguous circle pixels covers such a pair, so a
// pixel that fails cannot be a corner. Writes the offsets (0..n-1) of the pixels that pass
// to out (room for n), in increasing order, and returns their count. Needs a 3-pixel margin.
int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out);

// FAST-9's full segment test at centre: true when 9 contiguous pixels of the radius-3
// Bresenham circle are all brighter than centre + threshold or all darker than
// centre - threshold (integer comparisons, no saturation). Needs a 3-pixel margin and, for
// the SIMD version, which reads 8 bytes from x - 3 on each of the 7 rows, a 4th pixel on the
// right.
bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold);

// 8x8 samples at fraction (fx, fy) of the top-left pixel, interpolated along rows first:
// h = p0 + fx (p1 - p0) on each row, then h_r + fy (h_{r+1} - h_r); and the 1-D moments
// against tmpl/grad. Reads a 9x9 block.
AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias);

// Writes g (n entries) and returns its sums; n a multiple of 4.
DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g);

// Reads the 9x9 block at top_left; sums in row-major order.
BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w);

}  // namespace scalar

// SIMD versions: same contracts. halfSample and warpBilinear end each row with an overlapping
// vector block; sampleBilinear finishes widths that are not a multiple of 4 with the scalar
// code.
void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h);
PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl);
void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width,
                    int height, float* out);
AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias);
void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out);
// Eight outputs per step (the last step overlaps the previous one); n < 8 or a stride above
// 32767 runs the scalar code.
void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst);
GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride);
// Sixteen pixels per step, the rest with the scalar code.
int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out);
// The 16 circle pixels in one vector (7 row loads, lanes picked by masks), two compares and a
// table of the 9-arc masks; a negative threshold runs the scalar code.
bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold);
AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias);
DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g);
// Four lanes a row; the weighted sums round differently from the scalar order.
BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w);

}  // namespace flyvo::vision
