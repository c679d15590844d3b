#include "flyvo/vision/kernels.h"

#include <algorithm>
#include <bit>
#include <cstring>

#include <emmintrin.h>

#include "kernels_simd.h"

// The SSE2 kernels. CMake builds this file when the target processor has SSE2.
#if !defined(__SSE2__)
#error "kernels_sse2.cpp needs SSE2"
#endif

namespace flyvo::vision {

const char* simdPathName() { return "sse2"; }

namespace {
#include "kernels_simd4_ops.inc"
inline void storeI(std::int32_t* p, I4 v) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v); }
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
  kernels_detail::loadTapPairs4(data, stride, xs, ys, pairs);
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

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h) {
  const __m128i low_bytes = _mm_set1_epi16(0x00ff);
  const __m128i two = _mm_set1_epi16(2);
  kernels_detail::halfSampleRows<16>(
      src, src_stride, dst, dst_stride, w, h,
      [&](const std::uint8_t* r0, const std::uint8_t* r1, std::uint8_t* d, int x) {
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
      });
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
  return kernels_detail::fastPretestTail(centre, stride, i, n, threshold, out, k);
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
  const auto bright =
      static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(circle, hi), zero))) ^ 0xffffu;
  const auto dark = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_subs_epu8(lo, circle), zero))) ^ 0xffffu;
  return kernels_detail::kNineArc.has(bright) || kernels_detail::kNineArc.has(dark);
}

#include "kernels_simd4.inc"

}  // namespace flyvo::vision
