#include "flyvo/vision/kernels.h"

#include <algorithm>
#include <bit>
#include <cstring>

#if defined(__ARM_NEON)
#include <arm_neon.h>
#define FLYVO_SIMD_NEON 1
#elif defined(__SSE2__)
#include <emmintrin.h>
#define FLYVO_SIMD_SSE2 1
#endif

namespace flyvo::vision {

namespace {
// FAST's Bresenham circle of radius 3, clockwise from the top.
constexpr int kFastCircleX[16] = {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1};
constexpr int kFastCircleY[16] = {-3, -3, -2, -1, 0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3};

// True when the 16-bit circle mask (bit i = circle pixel i) holds 9 contiguous set bits.
constexpr bool hasNineContiguous(std::uint32_t mask16) {
  const std::uint32_t m = mask16 | (mask16 << 16);  // unroll the circle so arcs may wrap
  std::uint32_t run = m & (m >> 1);  // runs of 2 start here
  run &= run >> 2;                   // of 4
  run &= run >> 4;                   // of 8
  return (run & (m >> 8)) != 0;      // of 9
}
}  // namespace

const char* simdPathName() {
#if defined(FLYVO_SIMD_NEON)
  return "neon";
#elif defined(FLYVO_SIMD_SSE2)
  return "sse2";
#else
  return "scalar";
#endif
}

namespace scalar {

namespace {
void halfSampleRow(const std::uint8_t* r0, const std::uint8_t* r1, std::uint8_t* d, int x_begin, int x_end) {
  for (int x = x_begin; x < x_end; ++x) {
    const int sum = r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1];
    d[x] = static_cast<std::uint8_t>((sum + 2) >> 2);
  }
}

inline float bilinearTap(const std::uint8_t* p, const std::uint8_t* q, int c, const BilinearWeights& w) {
  return w.w00 * static_cast<float>(p[c]) + w.w01 * static_cast<float>(p[c + 1]) +
         w.w10 * static_cast<float>(q[c]) + w.w11 * static_cast<float>(q[c + 1]);
}
// Samples c_begin..c_end-1 of a warped row starting at (ur, vr).
void warpRow(const std::uint8_t* data, std::ptrdiff_t stride, float ur, float vr, float du_x, float du_y, int c_begin,
             int c_end, float* out) {
  for (int c = c_begin; c < c_end; ++c) {
    const float u = ur + static_cast<float>(c) * du_x;
    const float v = vr + static_cast<float>(c) * du_y;
    const int x = static_cast<int>(u);
    const int y = static_cast<int>(v);
    const float fx = u - static_cast<float>(x);
    const float fy = v - static_cast<float>(y);
    const std::uint8_t* p = data + y * stride + x;
    const float top = static_cast<float>(p[0]) + fx * static_cast<float>(p[1] - p[0]);
    const float bot = static_cast<float>(p[stride]) + fx * static_cast<float>(p[stride + 1] - p[stride]);
    out[c] = top + fy * (bot - top);
  }
}
}  // namespace

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w, int h) {
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = src + 2 * y * src_stride;
    halfSampleRow(r0, r0 + src_stride, dst + y * dst_stride, 0, w);
  }
}

void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst) {
  for (int i = 0; i < n; ++i) {
    const std::uint8_t* p = src + xy[2 * i + 1] * stride + xy[2 * i];
    const int ax = fx[i], ay = fy[i];
    const int top = p[0] * (kRemapOne - ax) + p[1] * ax;
    const int bot = p[stride] * (kRemapOne - ax) + p[stride + 1] * ax;
    dst[i] = static_cast<std::uint8_t>((top * (kRemapOne - ay) + bot * ay + (1 << 19)) >> 20);
  }
}

PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl) {
  PatchSums8 s;
  for (int r = 0; r < 8; ++r) {
    const std::uint8_t* row = img + r * stride;
    const std::uint8_t* t = tmpl + r * 8;
    for (int c = 0; c < 8; ++c) {
      const std::int32_t v = row[c];
      s.sum += v;
      s.sumsq += v * v;
      s.cross += v * static_cast<std::int32_t>(t[c]);
    }
  }
  return s;
}

void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width, int height,
                    float* out) {
  for (int r = 0; r < height; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    for (int c = 0; c < width; ++c) *out++ = bilinearTap(p, q, c, w);
  }
}

AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias) {
  AlignMoments m;
  for (int r = 0; r < n; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    for (int c = 0; c < n; ++c) {
      const int k = r * n + c;
      const float res = bilinearTap(p, q, c, w) - gain * tmpl[k] - bias;
      m.e2 += res * res;
      m.gx += res * gx[k];
      m.gy += res * gy[k];
      m.t += res * tmpl[k];
      m.one += res;
    }
  }
  return m;
}

void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out) {
  for (int r = 0; r < size; ++r) {
    const float ur = g.u0 + static_cast<float>(r) * g.dv_x;
    const float vr = g.v0 + static_cast<float>(r) * g.dv_y;
    warpRow(data, stride, ur, vr, g.du_x, g.du_y, 0, size, out + r * size);
  }
}

GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride) {
  GradientSums8 g;
  for (int r = 0; r < 8; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    for (int c = 0; c < 8; ++c) {
      const int dx = p[c + 1] - p[c - 1];
      const int dy = p[c + stride] - p[c - stride];
      g.xx += dx * dx;
      g.xy += dx * dy;
      g.yy += dy * dy;
    }
  }
  return g;
}

int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out) {
  int k = 0;
  for (int i = 0; i < n; ++i) {
    const std::uint8_t* c = centre + i;
    const int hi = c[0] + threshold;
    const int lo = c[0] - threshold;
    const int up = c[-3 * stride], right = c[3], down = c[3 * stride], left = c[-3];
    // Two neighbouring compass pixels: (up or down) and (right or left).
    const bool bright = (up > hi || down > hi) && (right > hi || left > hi);
    const bool dark = (up < lo || down < lo) && (right < lo || left < lo);
    if (bright || dark) out[k++] = i;
  }
  return k;
}

bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold) {
  const int hi = centre[0] + threshold;
  const int lo = centre[0] - threshold;
  std::uint32_t bright = 0;
  std::uint32_t dark = 0;
  for (int i = 0; i < 16; ++i) {
    const int p = centre[kFastCircleY[i] * stride + kFastCircleX[i]];
    bright |= static_cast<std::uint32_t>(p > hi) << i;
    dark |= static_cast<std::uint32_t>(p < lo) << i;
  }
  return hasNineContiguous(bright) || hasNineContiguous(dark);
}

AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias) {
  // Each image row is interpolated horizontally once and serves two output rows.
  auto across = [fx](const std::uint8_t* p, float* h) {
    for (int c = 0; c < 8; ++c) {
      const float a = static_cast<float>(p[c]);
      h[c] = a + fx * (static_cast<float>(p[c + 1]) - a);
    }
  };
  AlignMoments1D m;
  float above[8], below[8];
  across(top_left, above);
  for (int r = 0; r < 8; ++r) {
    across(top_left + (r + 1) * stride, below);
    for (int c = 0; c < 8; ++c) {
      const int k = r * 8 + c;
      const float res = above[c] + fy * (below[c] - above[c]) - tmpl[k] - bias;
      m.g += res * grad[k];
      m.one += res;
    }
    std::copy(below, below + 8, above);
  }
  return m;
}

DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g) {
  DirectionalGradient s;
  for (int k = 0; k < n; ++k) {
    g[k] = gx[k] * dx + gy[k] * dy;
    s.gg += g[k] * g[k];
    s.g += g[k];
  }
  return s;
}

BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w) {
  BlockSums8 s;
  for (int a = 0; a < 2; ++a) {
    for (int b = 0; b < 2; ++b) {
      for (int r = 0; r < 8; ++r) {
        const std::uint8_t* p = top_left + (r + a) * stride + b;
        for (int c = 0; c < 8; ++c) {
          const auto v = static_cast<float>(p[c]);
          s.weighted[2 * a + b] += v * w[r * 8 + c];
          s.plain[2 * a + b] += v;
        }
      }
    }
  }
  return s;
}

}  // namespace scalar

#if defined(FLYVO_SIMD_SSE2) || defined(FLYVO_SIMD_NEON)
namespace {
// The SIMD segment test loads 8 pixels (x - 3 .. x + 4) of each circle row and keeps, in the
// low half, rows -3, -2, -1 where they cross the circle (lanes 0..6 = dx -3..3) plus (3, 0)
// in lane 7; in the high half rows 3, 2, 1 the same way plus (-3, 0) in lane 7. Lane k holds
// circle pixel kFastLaneCircle[k]: the top arc in order, the bottom one mirrored.
constexpr int kFastLaneCircle[16] = {13, 14, 15, 0, 1, 2, 3, 4, 11, 10, 9, 8, 7, 6, 5, 12};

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
constexpr NineArcTable kNineArc = makeNineArcTable();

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
}  // namespace
#endif

#if defined(FLYVO_SIMD_SSE2)

namespace {
// Thin wrappers so the float kernels below are written once for SSE2 and NEON.
using F4 = __m128;
using I4 = __m128i;
inline F4 splat(float v) { return _mm_set1_ps(v); }
inline F4 add(F4 a, F4 b) { return _mm_add_ps(a, b); }
inline F4 sub(F4 a, F4 b) { return _mm_sub_ps(a, b); }
inline F4 mul(F4 a, F4 b) { return _mm_mul_ps(a, b); }
inline F4 loadF(const float* p) { return _mm_loadu_ps(p); }
inline void storeF(float* p, F4 v) { _mm_storeu_ps(p, v); }
inline I4 truncToInt(F4 v) { return _mm_cvttps_epi32(v); }  // toward zero, as static_cast<int>
inline F4 toFloat(I4 v) { return _mm_cvtepi32_ps(v); }
inline void storeI(std::int32_t* p, I4 v) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v); }
inline I4 subI(I4 a, I4 b) { return _mm_sub_epi32(a, b); }
inline F4 load4AsFloat(const std::uint8_t* p) {
  std::int32_t bits;
  std::memcpy(&bits, p, 4);
  const __m128i zero = _mm_setzero_si128();
  const __m128i v16 = _mm_unpacklo_epi8(_mm_cvtsi32_si128(bits), zero);
  return _mm_cvtepi32_ps(_mm_unpacklo_epi16(v16, zero));
}
inline float horizontalSum(F4 v) {
  alignas(16) float l[4];
  _mm_store_ps(l, v);
  return (l[0] + l[1]) + (l[2] + l[3]);
}
inline std::int32_t horizontalSum(__m128i v) {
  alignas(16) std::int32_t l[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(l), v);
  return (l[0] + l[1]) + (l[2] + l[3]);
}
// Eight pixels as two float vectors, and their sum.
inline void load8AsFloat(const std::uint8_t* p, F4* lo, F4* hi) {
  const __m128i zero = _mm_setzero_si128();
  const __m128i v16 = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), zero);
  *lo = _mm_cvtepi32_ps(_mm_unpacklo_epi16(v16, zero));
  *hi = _mm_cvtepi32_ps(_mm_unpackhi_epi16(v16, zero));
}
inline int byteSum8(const std::uint8_t* p) {
  return _mm_cvtsi128_si32(_mm_sad_epu8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), _mm_setzero_si128()));
}
inline void gatherTaps4(const std::uint8_t* data, std::ptrdiff_t stride, const std::int32_t* xs, const std::int32_t* ys,
                        I4* t0, I4* t1, I4* b0, I4* b1) {
  alignas(16) std::uint16_t pairs[8];
  loadTapPairs4(data, stride, xs, ys, pairs);
  const __m128i v = _mm_load_si128(reinterpret_cast<const __m128i*>(pairs));
  const __m128i zero = _mm_setzero_si128();
  const __m128i left = _mm_and_si128(v, _mm_set1_epi16(0x00ff));  // little endian: left pixel low
  const __m128i right = _mm_srli_epi16(v, 8);
  *t0 = _mm_unpacklo_epi16(left, zero);
  *b0 = _mm_unpackhi_epi16(left, zero);
  *t1 = _mm_unpacklo_epi16(right, zero);
  *b1 = _mm_unpackhi_epi16(right, zero);
}
}  // namespace

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w, int h) {
  const __m128i low_bytes = _mm_set1_epi16(0x00ff);
  const __m128i two = _mm_set1_epi16(2);
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = src + 2 * y * src_stride;
    const std::uint8_t* r1 = r0 + src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    if (w < 16) {
      scalar::halfSampleRow(r0, r1, d, 0, w);
      continue;
    }
    // The last block is moved back to end at w and overlaps the previous one: rewriting a
    // few outputs with the same values is cheaper than a scalar tail.
    for (int x0 = 0; x0 < w; x0 += 16) {
      const int x = x0 + 16 <= w ? x0 : w - 16;
      __m128i half[2];
      for (int k = 0; k < 2; ++k) {
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r0 + 2 * x + 16 * k));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r1 + 2 * x + 16 * k));
        // Each 16-bit lane holds a horizontal pixel pair: add its two bytes.
        const __m128i sa = _mm_add_epi16(_mm_and_si128(a, low_bytes), _mm_srli_epi16(a, 8));
        const __m128i sb = _mm_add_epi16(_mm_and_si128(b, low_bytes), _mm_srli_epi16(b, 8));
        half[k] = _mm_srli_epi16(_mm_add_epi16(_mm_add_epi16(sa, sb), two), 2);
      }
      _mm_storeu_si128(reinterpret_cast<__m128i*>(d + x), _mm_packus_epi16(half[0], half[1]));
    }
  }
}

PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl) {
  const __m128i zero = _mm_setzero_si128();
  __m128i sum = zero, sumsq = zero, cross = zero;
  for (int r = 0; r < 8; ++r) {
    const __m128i v8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(img + r * stride));
    const __m128i t8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(tmpl + r * 8));
    const __m128i v16 = _mm_unpacklo_epi8(v8, zero);
    const __m128i t16 = _mm_unpacklo_epi8(t8, zero);
    sum = _mm_add_epi32(sum, _mm_sad_epu8(v8, zero));
    sumsq = _mm_add_epi32(sumsq, _mm_madd_epi16(v16, v16));
    cross = _mm_add_epi32(cross, _mm_madd_epi16(v16, t16));
  }
  PatchSums8 s;
  s.sum = _mm_cvtsi128_si32(sum);  // the SAD of 8 bytes lands in the low 32-bit lane
  s.sumsq = horizontalSum(sumsq);
  s.cross = horizontalSum(cross);
  return s;
}

namespace {
// Eight outputs of remapBilinear10 from xy/fx/fy at index i.
inline void remap8(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                   const std::uint16_t* fy, int i, std::uint8_t* dst) {
  const __m128i zero = _mm_setzero_si128();
  const __m128i one = _mm_set1_epi16(kRemapOne);
  // Source offsets y0 * stride + x0 with one multiply-add per pixel pair (x0, y0).
  const __m128i to_offset = _mm_set1_epi32(static_cast<std::int32_t>((stride << 16) | 1));
  alignas(16) std::int32_t off[8];
  _mm_store_si128(reinterpret_cast<__m128i*>(off),
                  _mm_madd_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(xy + 2 * i)), to_offset));
  _mm_store_si128(reinterpret_cast<__m128i*>(off + 4),
                  _mm_madd_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(xy + 2 * i + 8)), to_offset));
  // Gather each pixel's horizontal pair (two bytes) of the top and of the bottom row.
  __m128i t = zero, b = zero;
  auto pair = [&](int k) {
    std::uint16_t v;
    std::memcpy(&v, src + off[k], 2);
    return static_cast<int>(v);
  };
  auto pair_below = [&](int k) {
    std::uint16_t v;
    std::memcpy(&v, src + off[k] + stride, 2);
    return static_cast<int>(v);
  };
  t = _mm_insert_epi16(t, pair(0), 0);
  b = _mm_insert_epi16(b, pair_below(0), 0);
  t = _mm_insert_epi16(t, pair(1), 1);
  b = _mm_insert_epi16(b, pair_below(1), 1);
  t = _mm_insert_epi16(t, pair(2), 2);
  b = _mm_insert_epi16(b, pair_below(2), 2);
  t = _mm_insert_epi16(t, pair(3), 3);
  b = _mm_insert_epi16(b, pair_below(3), 3);
  t = _mm_insert_epi16(t, pair(4), 4);
  b = _mm_insert_epi16(b, pair_below(4), 4);
  t = _mm_insert_epi16(t, pair(5), 5);
  b = _mm_insert_epi16(b, pair_below(5), 5);
  t = _mm_insert_epi16(t, pair(6), 6);
  b = _mm_insert_epi16(b, pair_below(6), 6);
  t = _mm_insert_epi16(t, pair(7), 7);
  b = _mm_insert_epi16(b, pair_below(7), 7);
  // Weight pairs (1024 - f, f) per pixel, the layout madd wants against (p0, p1).
  const __m128i vfx = _mm_loadu_si128(reinterpret_cast<const __m128i*>(fx + i));
  const __m128i vfy = _mm_loadu_si128(reinterpret_cast<const __m128i*>(fy + i));
  const __m128i gx = _mm_sub_epi16(one, vfx), gy = _mm_sub_epi16(one, vfy);
  const __m128i wx[2] = {_mm_unpacklo_epi16(gx, vfx), _mm_unpackhi_epi16(gx, vfx)};
  const __m128i wy[2] = {_mm_unpacklo_epi16(gy, vfy), _mm_unpackhi_epi16(gy, vfy)};
  const __m128i tp[2] = {_mm_unpacklo_epi8(t, zero), _mm_unpackhi_epi8(t, zero)};
  const __m128i bp[2] = {_mm_unpacklo_epi8(b, zero), _mm_unpackhi_epi8(b, zero)};
  const __m128i low9 = _mm_set1_epi32(511);
  const __m128i half = _mm_set1_epi32(1 << 19);
  __m128i out[2];
  for (int h = 0; h < 2; ++h) {
    const __m128i top = _mm_madd_epi16(tp[h], wx[h]);  // < 2^18
    const __m128i bot = _mm_madd_epi16(bp[h], wx[h]);
    // SSE2 has no 32-bit multiply: split top and bot at bit 9 so each half times the 11-bit
    // vertical weights is again one 16-bit multiply-add; top * (1024 - fy) + bot * fy =
    // 512 (top_hi (1024 - fy) + bot_hi fy) + (top_lo (1024 - fy) + bot_lo fy), exactly.
    const __m128i hi = _mm_or_si128(_mm_srli_epi32(top, 9), _mm_slli_epi32(_mm_srli_epi32(bot, 9), 16));
    const __m128i lo = _mm_or_si128(_mm_and_si128(top, low9), _mm_slli_epi32(_mm_and_si128(bot, low9), 16));
    const __m128i sum = _mm_add_epi32(_mm_slli_epi32(_mm_madd_epi16(hi, wy[h]), 9), _mm_madd_epi16(lo, wy[h]));
    out[h] = _mm_srli_epi32(_mm_add_epi32(sum, half), 20);
  }
  const __m128i v16 = _mm_packs_epi32(out[0], out[1]);  // 0..255, no saturation
  _mm_storel_epi64(reinterpret_cast<__m128i*>(dst + i), _mm_packus_epi16(v16, v16));
}
}  // namespace

void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst) {
  if (n < 8 || stride > 32767 || stride < 0) {
    scalar::remapBilinear10(src, stride, xy, fx, fy, n, dst);
    return;
  }
  for (int i0 = 0; i0 < n; i0 += 8) remap8(src, stride, xy, fx, fy, i0 + 8 <= n ? i0 : n - 8, dst);
}

GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride) {
  const __m128i zero = _mm_setzero_si128();
  const auto load8 = [&](const std::uint8_t* q) {
    return _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(q)), zero);
  };
  __m128i xx = zero, xy = zero, yy = zero;
  for (int r = 0; r < 8; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const __m128i gx = _mm_sub_epi16(load8(p + 1), load8(p - 1));
    const __m128i gy = _mm_sub_epi16(load8(p + stride), load8(p - stride));
    xx = _mm_add_epi32(xx, _mm_madd_epi16(gx, gx));
    xy = _mm_add_epi32(xy, _mm_madd_epi16(gx, gy));
    yy = _mm_add_epi32(yy, _mm_madd_epi16(gy, gy));
  }
  return {horizontalSum(xx), horizontalSum(xy), horizontalSum(yy)};
}

int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out) {
  const __m128i zero = _mm_setzero_si128();
  const __m128i t = _mm_set1_epi8(static_cast<char>(static_cast<std::uint8_t>(std::clamp(threshold, 0, 255))));
  const auto load = [](const std::uint8_t* q) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q)); };
  int k = 0;
  int i = 0;
  for (; i + 16 <= n; i += 16) {
    const std::uint8_t* c = centre + i;
    const __m128i v = load(c);
    // Saturating bounds: a centre + threshold above 255 (or below 0) admits no pixel, as in
    // the scalar test with ints.
    const __m128i hi = _mm_adds_epu8(v, t);
    const __m128i lo = _mm_subs_epu8(v, t);
    const __m128i up = load(c - 3 * stride), down = load(c + 3 * stride), left = load(c - 3), right = load(c + 3);
    // (up or down brighter) and (right or left brighter) is min(max(up, down), max(right, left))
    // brighter; the dark pair likewise with min and max swapped. p - hi saturates to 0 unless
    // p > hi.
    const __m128i bright_floor = _mm_min_epu8(_mm_max_epu8(up, down), _mm_max_epu8(right, left));
    const __m128i dark_ceil = _mm_max_epu8(_mm_min_epu8(up, down), _mm_min_epu8(right, left));
    const __m128i neither =
        _mm_cmpeq_epi8(_mm_or_si128(_mm_subs_epu8(bright_floor, hi), _mm_subs_epu8(lo, dark_ceil)), zero);
    auto mask = static_cast<unsigned>(_mm_movemask_epi8(neither)) ^ 0xffffu;
    while (mask != 0) {
      out[k++] = i + std::countr_zero(mask);
      mask &= mask - 1;
    }
  }
  if (i < n) {
    const int m = scalar::fastPretest(centre + i, stride, n - i, threshold, out + k);
    for (int j = 0; j < m; ++j) out[k + j] += i;
    k += m;
  }
  return k;
}

bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold) {
  if (threshold < 0) return scalar::fast9SegmentTest(centre, stride, threshold);
  const auto row = [&](int dy) { return _mm_loadl_epi64(reinterpret_cast<const __m128i*>(centre + dy * stride - 3)); };
  const auto lanes = [](long long bytes) { return _mm_set1_epi64x(bytes); };
  const __m128i r0 = row(0);
  const __m128i outer = _mm_and_si128(_mm_unpacklo_epi64(row(-3), row(3)), lanes(0x000000ffffff0000));
  const __m128i mid = _mm_and_si128(_mm_unpacklo_epi64(row(-2), row(2)), lanes(0x0000ff000000ff00));
  const __m128i inner = _mm_and_si128(_mm_unpacklo_epi64(row(-1), row(1)), lanes(0x00ff0000000000ff));
  // Byte 6 of row 0 (dx = 3) to lane 7, byte 0 (dx = -3) to lane 15.
  const __m128i side = _mm_and_si128(_mm_unpacklo_epi64(_mm_slli_epi64(r0, 8), _mm_slli_epi64(r0, 56)),
                                     lanes(static_cast<long long>(0xff00000000000000ull)));
  const __m128i circle = _mm_or_si128(_mm_or_si128(outer, mid), _mm_or_si128(inner, side));
  // The centre (byte 3 of row 0) in every lane; saturated bounds admit no pixel where
  // centre + threshold > 255 or centre - threshold < 0, as the integer test.
  __m128i c = _mm_unpacklo_epi8(r0, r0);
  c = _mm_shuffle_epi32(_mm_shufflelo_epi16(c, _MM_SHUFFLE(3, 3, 3, 3)), 0);
  const __m128i t = _mm_set1_epi8(static_cast<char>(static_cast<std::uint8_t>(std::min(threshold, 255))));
  const __m128i hi = _mm_adds_epu8(c, t);
  const __m128i lo = _mm_subs_epu8(c, t);
  const __m128i zero = _mm_setzero_si128();
  const auto bright = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(circle, hi), zero))) ^ 0xffffu;
  const auto dark = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(lo, circle), zero))) ^ 0xffffu;
  return kNineArc.has(bright) || kNineArc.has(dark);
}

#elif defined(FLYVO_SIMD_NEON)

namespace {
using F4 = float32x4_t;
using I4 = int32x4_t;
inline F4 splat(float v) { return vdupq_n_f32(v); }
inline F4 add(F4 a, F4 b) { return vaddq_f32(a, b); }
inline F4 sub(F4 a, F4 b) { return vsubq_f32(a, b); }
inline F4 mul(F4 a, F4 b) { return vmulq_f32(a, b); }
inline F4 loadF(const float* p) { return vld1q_f32(p); }
inline void storeF(float* p, F4 v) { vst1q_f32(p, v); }
inline I4 truncToInt(F4 v) { return vcvtq_s32_f32(v); }  // toward zero, as static_cast<int>
inline F4 toFloat(I4 v) { return vcvtq_f32_s32(v); }
inline void storeI(std::int32_t* p, I4 v) { vst1q_s32(p, v); }
inline I4 subI(I4 a, I4 b) { return vsubq_s32(a, b); }
inline F4 load4AsFloat(const std::uint8_t* p) {
  std::uint32_t bits;
  std::memcpy(&bits, p, 4);
  const uint16x8_t v16 = vmovl_u8(vreinterpret_u8_u32(vdup_n_u32(bits)));
  return vcvtq_f32_u32(vmovl_u16(vget_low_u16(v16)));
}
inline float horizontalSum(F4 v) {
  return (vgetq_lane_f32(v, 0) + vgetq_lane_f32(v, 1)) + (vgetq_lane_f32(v, 2) + vgetq_lane_f32(v, 3));
}
inline void load8AsFloat(const std::uint8_t* p, F4* lo, F4* hi) {
  const uint16x8_t v16 = vmovl_u8(vld1_u8(p));
  *lo = vcvtq_f32_u32(vmovl_u16(vget_low_u16(v16)));
  *hi = vcvtq_f32_u32(vmovl_u16(vget_high_u16(v16)));
}
inline int byteSum8(const std::uint8_t* p) { return vaddlv_u8(vld1_u8(p)); }
inline void gatherTaps4(const std::uint8_t* data, std::ptrdiff_t stride, const std::int32_t* xs, const std::int32_t* ys,
                        I4* t0, I4* t1, I4* b0, I4* b1) {
  alignas(16) std::uint16_t pairs[8];
  loadTapPairs4(data, stride, xs, ys, pairs);
  const uint16x8_t v = vld1q_u16(pairs);
  const uint16x8_t left = vandq_u16(v, vdupq_n_u16(0x00ff));  // little endian: left pixel low
  const uint16x8_t right = vshrq_n_u16(v, 8);
  *t0 = vreinterpretq_s32_u32(vmovl_u16(vget_low_u16(left)));
  *b0 = vreinterpretq_s32_u32(vmovl_u16(vget_high_u16(left)));
  *t1 = vreinterpretq_s32_u32(vmovl_u16(vget_low_u16(right)));
  *b1 = vreinterpretq_s32_u32(vmovl_u16(vget_high_u16(right)));
}
}  // namespace

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w, int h) {
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* r0 = src + 2 * y * src_stride;
    const std::uint8_t* r1 = r0 + src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    if (w < 8) {
      scalar::halfSampleRow(r0, r1, d, 0, w);
      continue;
    }
    // As on SSE2: the last block overlaps the previous one instead of a scalar tail.
    for (int x0 = 0; x0 < w; x0 += 8) {
      const int x = x0 + 8 <= w ? x0 : w - 8;
      // Pairwise widening adds of both rows, then a rounding narrowing shift: (s + 2) >> 2.
      const uint16x8_t s = vpadalq_u8(vpaddlq_u8(vld1q_u8(r0 + 2 * x)), vld1q_u8(r1 + 2 * x));
      vst1_u8(d + x, vrshrn_n_u16(s, 2));
    }
  }
}

PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl) {
  uint16x8_t sum = vdupq_n_u16(0);
  uint32x4_t sumsq = vdupq_n_u32(0), cross = vdupq_n_u32(0);
  for (int r = 0; r < 8; ++r) {
    const uint8x8_t v8 = vld1_u8(img + r * stride);
    const uint16x8_t v16 = vmovl_u8(v8);
    const uint16x8_t t16 = vmovl_u8(vld1_u8(tmpl + r * 8));
    sum = vaddw_u8(sum, v8);  // at most 8 * 255 per lane
    sumsq = vmlal_u16(sumsq, vget_low_u16(v16), vget_low_u16(v16));
    sumsq = vmlal_u16(sumsq, vget_high_u16(v16), vget_high_u16(v16));
    cross = vmlal_u16(cross, vget_low_u16(v16), vget_low_u16(t16));
    cross = vmlal_u16(cross, vget_high_u16(v16), vget_high_u16(t16));
  }
  PatchSums8 s;
  s.sum = static_cast<std::int32_t>(vaddlvq_u16(sum));
  s.sumsq = static_cast<std::int32_t>(vaddvq_u32(sumsq));
  s.cross = static_cast<std::int32_t>(vaddvq_u32(cross));
  return s;
}

void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst) {
  if (n < 8 || stride > 32767 || stride < 0) {
    scalar::remapBilinear10(src, stride, xy, fx, fy, n, dst);
    return;
  }
  const uint16x8_t one = vdupq_n_u16(kRemapOne);
  const int16x4_t vstride = vdup_n_s16(static_cast<std::int16_t>(stride));
  for (int i0 = 0; i0 < n; i0 += 8) {
    const int i = i0 + 8 <= n ? i0 : n - 8;  // the last step overlaps the previous one
    const int16x8x2_t q = vld2q_s16(xy + 2 * i);  // val[0] = x0, val[1] = y0
    alignas(16) std::int32_t off[8];
    vst1q_s32(off, vmlal_s16(vmovl_s16(vget_low_s16(q.val[0])), vget_low_s16(q.val[1]), vstride));
    vst1q_s32(off + 4, vmlal_s16(vmovl_s16(vget_high_s16(q.val[0])), vget_high_s16(q.val[1]), vstride));
    // Each pixel's horizontal byte pair of the top and of the bottom row, one lane load each.
    uint16x8_t t = vdupq_n_u16(0), b = vdupq_n_u16(0);
    const std::uint8_t* below = src + stride;
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[0]), t, 0);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[0]), b, 0);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[1]), t, 1);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[1]), b, 1);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[2]), t, 2);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[2]), b, 2);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[3]), t, 3);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[3]), b, 3);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[4]), t, 4);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[4]), b, 4);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[5]), t, 5);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[5]), b, 5);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[6]), t, 6);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[6]), b, 6);
    t = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(src + off[7]), t, 7);
    b = vld1q_lane_u16(reinterpret_cast<const std::uint16_t*>(below + off[7]), b, 7);
    const uint16x8_t vfx = vld1q_u16(fx + i), vfy = vld1q_u16(fy + i);
    const uint16x8_t gx = vsubq_u16(one, vfx), gy = vsubq_u16(one, vfy);
    const uint16x8_t mask = vdupq_n_u16(0xff);
    // Little-endian lanes: the low byte is the left pixel.
    const uint16x8_t t0 = vandq_u16(t, mask), t1 = vshrq_n_u16(t, 8);
    const uint16x8_t b0 = vandq_u16(b, mask), b1 = vshrq_n_u16(b, 8);
    uint32x4_t res[2];
    for (int h = 0; h < 2; ++h) {
      const uint16x4_t g = h == 0 ? vget_low_u16(gx) : vget_high_u16(gx);
      const uint16x4_t f = h == 0 ? vget_low_u16(vfx) : vget_high_u16(vfx);
      const uint32x4_t top = vmlal_u16(vmull_u16(h == 0 ? vget_low_u16(t0) : vget_high_u16(t0), g),
                                       h == 0 ? vget_low_u16(t1) : vget_high_u16(t1), f);
      const uint32x4_t bot = vmlal_u16(vmull_u16(h == 0 ? vget_low_u16(b0) : vget_high_u16(b0), g),
                                       h == 0 ? vget_low_u16(b1) : vget_high_u16(b1), f);
      const uint32x4_t wy0 = vmovl_u16(h == 0 ? vget_low_u16(gy) : vget_high_u16(gy));
      const uint32x4_t wy1 = vmovl_u16(h == 0 ? vget_low_u16(vfy) : vget_high_u16(vfy));
      // < 2^28: no overflow; the rounding shift adds 2^19 as the scalar code does.
      res[h] = vrshrq_n_u32(vmlaq_u32(vmulq_u32(top, wy0), bot, wy1), 20);
    }
    vst1_u8(dst + i, vmovn_u16(vcombine_u16(vmovn_u32(res[0]), vmovn_u32(res[1]))));
  }
}

GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride) {
  int32x4_t xx = vdupq_n_s32(0), xy = xx, yy = xx;
  for (int r = 0; r < 8; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    // The wrapped unsigned difference read as signed is the exact difference.
    const int16x8_t gx = vreinterpretq_s16_u16(vsubl_u8(vld1_u8(p + 1), vld1_u8(p - 1)));
    const int16x8_t gy = vreinterpretq_s16_u16(vsubl_u8(vld1_u8(p + stride), vld1_u8(p - stride)));
    xx = vmlal_s16(vmlal_s16(xx, vget_low_s16(gx), vget_low_s16(gx)), vget_high_s16(gx), vget_high_s16(gx));
    xy = vmlal_s16(vmlal_s16(xy, vget_low_s16(gx), vget_low_s16(gy)), vget_high_s16(gx), vget_high_s16(gy));
    yy = vmlal_s16(vmlal_s16(yy, vget_low_s16(gy), vget_low_s16(gy)), vget_high_s16(gy), vget_high_s16(gy));
  }
  return {vaddvq_s32(xx), vaddvq_s32(xy), vaddvq_s32(yy)};
}

int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out) {
  const uint8x16_t t = vdupq_n_u8(static_cast<std::uint8_t>(std::clamp(threshold, 0, 255)));
  int k = 0;
  int i = 0;
  for (; i + 16 <= n; i += 16) {
    const std::uint8_t* c = centre + i;
    const uint8x16_t v = vld1q_u8(c);
    const uint8x16_t hi = vqaddq_u8(v, t);  // saturating, as on SSE2
    const uint8x16_t lo = vqsubq_u8(v, t);
    const uint8x16_t up = vld1q_u8(c - 3 * stride), down = vld1q_u8(c + 3 * stride);
    const uint8x16_t left = vld1q_u8(c - 3), right = vld1q_u8(c + 3);
    // As on SSE2: a bright pair is min(max(up, down), max(right, left)) brighter.
    const uint8x16_t bright = vcgtq_u8(vminq_u8(vmaxq_u8(up, down), vmaxq_u8(right, left)), hi);
    const uint8x16_t dark = vcltq_u8(vmaxq_u8(vminq_u8(up, down), vminq_u8(right, left)), lo);
    // One nibble per pixel (NEON has no movemask).
    const uint8x8_t nib = vshrn_n_u16(vreinterpretq_u16_u8(vorrq_u8(bright, dark)), 4);
    std::uint64_t bits = vget_lane_u64(vreinterpret_u64_u8(nib), 0);
    while (bits != 0) {
      const int j = std::countr_zero(bits) >> 2;
      out[k++] = i + j;
      bits &= ~(std::uint64_t{0xf} << (4 * j));
    }
  }
  if (i < n) {
    const int m = scalar::fastPretest(centre + i, stride, n - i, threshold, out + k);
    for (int j = 0; j < m; ++j) out[k + j] += i;
    k += m;
  }
  return k;
}

bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold) {
  if (threshold < 0) return scalar::fast9SegmentTest(centre, stride, threshold);
  const auto row = [&](int dy) { return vld1_u8(centre + dy * stride - 3); };
  const auto lanes = [](std::uint64_t bytes) { return vcreate_u8(bytes); };
  const uint8x8_t r0 = row(0);
  // The lane layout of the SSE2 version: the masks cover lanes 0..6, the shifted row 0 fills lane 7.
  const auto half = [&](int outer, int mid, int inner, uint8x8_t side) {
    return vbsl_u8(lanes(0x000000ffffff0000), row(outer),
                   vbsl_u8(lanes(0x0000ff000000ff00), row(mid), vbsl_u8(lanes(0x00ff0000000000ff), row(inner), side)));
  };
  const uint8x8_t r0_x3 = vreinterpret_u8_u64(vshl_n_u64(vreinterpret_u64_u8(r0), 8));    // dx = 3 in lane 7
  const uint8x8_t r0_xm3 = vreinterpret_u8_u64(vshl_n_u64(vreinterpret_u64_u8(r0), 56));  // dx = -3 in lane 7
  const uint8x16_t circle = vcombine_u8(half(-3, -2, -1, r0_x3), half(3, 2, 1, r0_xm3));
  const uint8x16_t c = vdupq_lane_u8(r0, 3);
  const uint8x16_t t = vdupq_n_u8(static_cast<std::uint8_t>(std::min(threshold, 255)));
  const uint8x16_t weights = {1, 2, 4, 8, 16, 32, 64, 128, 1, 2, 4, 8, 16, 32, 64, 128};
  const auto bits = [&](uint8x16_t m) {
    const uint8x16_t w = vandq_u8(m, weights);
    return static_cast<unsigned>(vaddv_u8(vget_low_u8(w))) | (static_cast<unsigned>(vaddv_u8(vget_high_u8(w))) << 8);
  };
  return kNineArc.has(bits(vcgtq_u8(circle, vqaddq_u8(c, t)))) || kNineArc.has(bits(vcltq_u8(circle, vqsubq_u8(c, t))));
}

#endif

#if defined(FLYVO_SIMD_SSE2) || defined(FLYVO_SIMD_NEON)

namespace {
// Four samples in the scalar order of operations (multiply, then left-to-right adds): where
// the compiler does not fuse multiply-adds this is bit-identical to scalar::sampleBilinear.
inline F4 bilinear4(const std::uint8_t* p, const std::uint8_t* q, F4 w00, F4 w01, F4 w10, F4 w11) {
  const F4 a = add(mul(w00, load4AsFloat(p)), mul(w01, load4AsFloat(p + 1)));
  return add(add(a, mul(w10, load4AsFloat(q))), mul(w11, load4AsFloat(q + 1)));
}
}  // namespace

void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width, int height,
                    float* out) {
  const F4 w00 = splat(w.w00), w01 = splat(w.w01), w10 = splat(w.w10), w11 = splat(w.w11);
  const int w4 = width & ~3;
  for (int r = 0; r < height; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    int c = 0;
    for (; c < w4; c += 4) storeF(out + c, bilinear4(p + c, q + c, w00, w01, w10, w11));
    if (c < width) scalar::sampleBilinear(p + c, stride, w, width - c, 1, out + c);
    out += width;
  }
}

AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias) {
  if ((n & 3) != 0) return scalar::alignMoments(top_left, stride, w, n, tmpl, gx, gy, gain, bias);
  const F4 w00 = splat(w.w00), w01 = splat(w.w01), w10 = splat(w.w10), w11 = splat(w.w11);
  const F4 vgain = splat(gain), vbias = splat(bias);
  F4 e2 = splat(0.0f), sgx = e2, sgy = e2, st = e2, s1 = e2;
  for (int r = 0; r < n; ++r) {
    const std::uint8_t* p = top_left + r * stride;
    const std::uint8_t* q = p + stride;
    for (int c = 0; c < n; c += 4) {
      const int k = r * n + c;
      const F4 t = loadF(tmpl + k);
      const F4 res = sub(sub(bilinear4(p + c, q + c, w00, w01, w10, w11), mul(vgain, t)), vbias);
      e2 = add(e2, mul(res, res));
      sgx = add(sgx, mul(res, loadF(gx + k)));
      sgy = add(sgy, mul(res, loadF(gy + k)));
      st = add(st, mul(res, t));
      s1 = add(s1, res);
    }
  }
  return {horizontalSum(e2), horizontalSum(sgx), horizontalSum(sgy), horizontalSum(st), horizontalSum(s1)};
}

void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out) {
  const F4 du_x = splat(g.du_x), du_y = splat(g.du_y);
  alignas(16) static constexpr float kLane[4] = {0.0f, 1.0f, 2.0f, 3.0f};
  const F4 lane = loadF(kLane);
  if (size < 4) {
    scalar::warpBilinear(data, stride, g, size, out);
    return;
  }
  for (int r = 0; r < size; ++r) {
    const float ur = g.u0 + static_cast<float>(r) * g.dv_x;
    const float vr = g.v0 + static_cast<float>(r) * g.dv_y;
    float* row_out = out + r * size;
    // Samples c..c+3 of this row. A row that is not a multiple of 4 ends with a block moved
    // back to end at `size`: the samples it repeats come out the same, as the arithmetic per
    // sample does not depend on the block.
    auto block = [&](int c) {
      const F4 cf = add(splat(static_cast<float>(c)), lane);  // exact: small integers
      const F4 u = add(splat(ur), mul(cf, du_x));
      const F4 v = add(splat(vr), mul(cf, du_y));
      const I4 xi = truncToInt(u);
      const I4 yi = truncToInt(v);
      const F4 fx = sub(u, toFloat(xi));
      const F4 fy = sub(v, toFloat(yi));
      std::int32_t xs[4], ys[4];
      storeI(xs, xi);
      storeI(ys, yi);
      I4 vt0, vt1, vb0, vb1;
      gatherTaps4(data, stride, xs, ys, &vt0, &vt1, &vb0, &vb1);
      const F4 top = add(toFloat(vt0), mul(fx, toFloat(subI(vt1, vt0))));
      const F4 bot = add(toFloat(vb0), mul(fx, toFloat(subI(vb1, vb0))));
      storeF(row_out + c, add(top, mul(fy, sub(bot, top))));
    };
    for (int c = 0; c + 4 <= size; c += 4) block(c);
    if ((size & 3) != 0) block(size - 4);
  }
}


AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias) {
  const F4 vfx = splat(fx), vfy = splat(fy), vbias = splat(bias);
  auto across = [&](const std::uint8_t* p, F4* lo, F4* hi) {
    const F4 a = load4AsFloat(p), b = load4AsFloat(p + 4);
    *lo = add(a, mul(vfx, sub(load4AsFloat(p + 1), a)));
    *hi = add(b, mul(vfx, sub(load4AsFloat(p + 5), b)));
  };
  F4 above_lo, above_hi, below_lo, below_hi;
  across(top_left, &above_lo, &above_hi);
  F4 sg = splat(0.0f), s1 = sg;
  for (int r = 0; r < 8; ++r) {
    across(top_left + (r + 1) * stride, &below_lo, &below_hi);
    const float* t = tmpl + r * 8;
    const float* gr = grad + r * 8;
    const F4 res_lo = sub(sub(add(above_lo, mul(vfy, sub(below_lo, above_lo))), loadF(t)), vbias);
    const F4 res_hi = sub(sub(add(above_hi, mul(vfy, sub(below_hi, above_hi))), loadF(t + 4)), vbias);
    sg = add(sg, add(mul(res_lo, loadF(gr)), mul(res_hi, loadF(gr + 4))));
    s1 = add(s1, add(res_lo, res_hi));
    above_lo = below_lo;
    above_hi = below_hi;
  }
  return {horizontalSum(sg), horizontalSum(s1)};
}

DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g) {
  if ((n & 3) != 0) return scalar::directionalGradient(gx, gy, n, dx, dy, g);
  const F4 vdx = splat(dx), vdy = splat(dy);
  F4 gg = splat(0.0f), gs = gg;
  for (int k = 0; k < n; k += 4) {
    const F4 v = add(mul(loadF(gx + k), vdx), mul(loadF(gy + k), vdy));
    storeF(g + k, v);
    gg = add(gg, mul(v, v));
    gs = add(gs, v);
  }
  return {horizontalSum(gg), horizontalSum(gs)};
}

BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w) {
  // Image row j serves the windows of row offset 0 as their row j (weights row j) and those
  // of offset 1 as their row j - 1: each row is converted once, and few vectors stay live.
  const F4 zero = splat(0.0f);
  F4 s00 = zero, s01 = zero, s10 = zero, s11 = zero;
  F4 w_prev0 = zero, w_prev1 = zero;
  int first = 0, middle = 0, last = 0;        // row sums of columns 0..7
  int first1 = 0, middle1 = 0, last1 = 0;     // of columns 1..8
  for (int j = 0; j <= 8; ++j) {
    const std::uint8_t* q = top_left + j * stride;
    F4 a0, a1, b0, b1;
    load8AsFloat(q, &a0, &a1);
    load8AsFloat(q + 1, &b0, &b1);
    const int sa = byteSum8(q), sb = byteSum8(q + 1);
    if (j == 0) {
      first = sa;
      first1 = sb;
    } else if (j == 8) {
      last = sa;
      last1 = sb;
    } else {
      middle += sa;
      middle1 += sb;
    }
    if (j > 0) {
      s10 = add(s10, add(mul(a0, w_prev0), mul(a1, w_prev1)));
      s11 = add(s11, add(mul(b0, w_prev0), mul(b1, w_prev1)));
    }
    if (j < 8) {
      const F4 w0 = loadF(w + j * 8), w1 = loadF(w + j * 8 + 4);
      s00 = add(s00, add(mul(a0, w0), mul(a1, w1)));
      s01 = add(s01, add(mul(b0, w0), mul(b1, w1)));
      w_prev0 = w0;
      w_prev1 = w1;
    }
  }
  BlockSums8 s;
  s.weighted[0] = horizontalSum(s00);
  s.weighted[1] = horizontalSum(s01);
  s.weighted[2] = horizontalSum(s10);
  s.weighted[3] = horizontalSum(s11);
  s.plain[0] = static_cast<float>(first + middle);
  s.plain[1] = static_cast<float>(first1 + middle1);
  s.plain[2] = static_cast<float>(middle + last);
  s.plain[3] = static_cast<float>(middle1 + last1);
  return s;
}

#else

void warpBilinear(const std::uint8_t* data, std::ptrdiff_t stride, const AffineGrid& g, int size, float* out) {
  scalar::warpBilinear(data, stride, g, size, out);
}
void remapBilinear10(const std::uint8_t* src, std::ptrdiff_t stride, const std::int16_t* xy, const std::uint16_t* fx,
                     const std::uint16_t* fy, int n, std::uint8_t* dst) {
  scalar::remapBilinear10(src, stride, xy, fx, fy, n, dst);
}

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w, int h) {
  scalar::halfSample(src, src_stride, dst, dst_stride, w, h);
}
PatchSums8 patchSums8x8(const std::uint8_t* img, std::ptrdiff_t stride, const std::uint8_t* tmpl) {
  return scalar::patchSums8x8(img, stride, tmpl);
}
void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width, int height,
                    float* out) {
  scalar::sampleBilinear(top_left, stride, w, width, height, out);
}
AlignMoments alignMoments(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int n,
                          const float* tmpl, const float* gx, const float* gy, float gain, float bias) {
  return scalar::alignMoments(top_left, stride, w, n, tmpl, gx, gy, gain, bias);
}
GradientSums8 gradientSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride) {
  return scalar::gradientSums8x8(top_left, stride);
}
int fastPretest(const std::uint8_t* centre, std::ptrdiff_t stride, int n, int threshold, std::int32_t* out) {
  return scalar::fastPretest(centre, stride, n, threshold, out);
}
bool fast9SegmentTest(const std::uint8_t* centre, std::ptrdiff_t stride, int threshold) {
  return scalar::fast9SegmentTest(centre, stride, threshold);
}

AlignMoments1D alignMoments1D8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, float fx, float fy,
                                 const float* tmpl, const float* grad, float bias) {
  return scalar::alignMoments1D8x8(top_left, stride, fx, fy, tmpl, grad, bias);
}
DirectionalGradient directionalGradient(const float* gx, const float* gy, int n, float dx, float dy, float* g) {
  return scalar::directionalGradient(gx, gy, n, dx, dy, g);
}
BlockSums8 blockSums8x8(const std::uint8_t* top_left, std::ptrdiff_t stride, const float* w) {
  return scalar::blockSums8x8(top_left, stride, w);
}

#endif

}  // namespace flyvo::vision
