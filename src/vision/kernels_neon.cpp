#include "flyvo/vision/kernels.h"

#include <algorithm>
#include <bit>
#include <cstring>

#include <arm_neon.h>

#include "kernels_simd.h"

// The NEON kernels. CMake builds this file when the target processor has NEON.
#if !defined(__ARM_NEON)
#error "kernels_neon.cpp needs NEON"
#endif

namespace flyvo::vision {

const char* simdPathName() { return "neon"; }

namespace {
#include "kernels_simd4_ops.inc"
inline void storeI(std::int32_t* p, I4 v) { vst1q_s32(p, v); }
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
  kernels_detail::loadTapPairs4(data, stride, xs, ys, pairs);
  const uint16x8_t v = vld1q_u16(pairs);
  const uint16x8_t left = vandq_u16(v, vdupq_n_u16(0x00ff));  // little endian: left pixel low
  const uint16x8_t right = vshrq_n_u16(v, 8);
  *t0 = vreinterpretq_s32_u32(vmovl_u16(vget_low_u16(left)));
  *b0 = vreinterpretq_s32_u32(vmovl_u16(vget_high_u16(left)));
  *t1 = vreinterpretq_s32_u32(vmovl_u16(vget_low_u16(right)));
  *b1 = vreinterpretq_s32_u32(vmovl_u16(vget_high_u16(right)));
}
}  // namespace

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h) {
  kernels_detail::halfSampleRows<8>(src, src_stride, dst, dst_stride, w, h,
                                    [](const std::uint8_t* r0, const std::uint8_t* r1, std::uint8_t* d, int x) {
                                      // Pairwise widening adds of both rows, then a rounding
                                      // narrowing shift: (s + 2) >> 2.
                                      const uint16x8_t s =
                                          vpadalq_u8(vpaddlq_u8(vld1q_u8(r0 + 2 * x)), vld1q_u8(r1 + 2 * x));
                                      vst1_u8(d + x, vrshrn_n_u16(s, 2));
                                    });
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
    const int i = i0 + 8 <= n ? i0 : n - 8;       // the last step overlaps the previous one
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
  return kernels_detail::fastPretestTail(centre, stride, i, n, threshold, out, k);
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
  return kernels_detail::kNineArc.has(bits(vcgtq_u8(circle, vqaddq_u8(c, t)))) ||
         kernels_detail::kNineArc.has(bits(vcltq_u8(circle, vqsubq_u8(c, t))));
}

#include "kernels_simd4.inc"

}  // namespace flyvo::vision
