#include "flyvo/vision/kernels.h"

#include <algorithm>
#include <bit>
#include <cstring>

#include "kernels_shared.h"

// The scalar reference kernels (namespace scalar): built on every target, as the portable
// path and as what the SIMD kernels are tested against.

namespace flyvo::vision {

using kernels_detail::halfSampleRow;
using kernels_detail::hasNineContiguous;
using kernels_detail::kFastCircleX;
using kernels_detail::kFastCircleY;

namespace scalar {

namespace {
inline float bilinearTap(const std::uint8_t* p, const std::uint8_t* q, int c, const BilinearWeights& w) {
  return w.w00 * static_cast<float>(p[c]) + w.w01 * static_cast<float>(p[c + 1]) + w.w10 * static_cast<float>(q[c]) +
         w.w11 * static_cast<float>(q[c + 1]);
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

void halfSample(const std::uint8_t* src, std::ptrdiff_t src_stride, std::uint8_t* dst, std::ptrdiff_t dst_stride, int w,
                int h) {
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

void sampleBilinear(const std::uint8_t* top_left, std::ptrdiff_t stride, const BilinearWeights& w, int width,
                    int height, float* out) {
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

}  // namespace flyvo::vision
