#include "flyvo/frontend/feature_align.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "flyvo/vision/interpolate.h"

namespace flyvo::frontend {

namespace {

// The patch size is a template parameter so the tracker's 8x8 case gets fixed-trip loops the
// compiler can unroll and vectorise; other sizes go through the same code.
template <int n>
Align2DResult align2DImpl(const ImageView8& cur, const float* ref_with_border, const Align2DConfig& config,
                          Eigen::Vector2f* px) {
  Align2DResult result;
  constexpr int kMax = n * n;
  float tmpl[kMax];
  float gx[kMax];
  float gy[kMax];
  const int nb = n + 2;
  // Jacobian of the residual w.r.t. (du, dv, gain, bias) is [gx, gy, T, 1]; with the
  // gain near 1 this is constant, which is what makes the compositional form cheap.
  float hxx = 0.0f, hxy = 0.0f, hxt = 0.0f, hx1 = 0.0f, hyy = 0.0f, hyt = 0.0f, hy1 = 0.0f, htt = 0.0f, ht1 = 0.0f;
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const int k = r * n + c;
      const float* p = ref_with_border + (r + 1) * nb + (c + 1);
      tmpl[k] = p[0];
      gx[k] = 0.5f * (p[1] - p[-1]);
      gy[k] = 0.5f * (p[nb] - p[-nb]);
    }
  }
  for (int k = 0; k < kMax; ++k) {
    hxx += gx[k] * gx[k];
    hxy += gx[k] * gy[k];
    hxt += gx[k] * tmpl[k];
    hx1 += gx[k];
    hyy += gy[k] * gy[k];
    hyt += gy[k] * tmpl[k];
    hy1 += gy[k];
    htt += tmpl[k] * tmpl[k];
    ht1 += tmpl[k];
  }
  Eigen::Matrix4f H;
  H << hxx, hxy, hxt, hx1, hxy, hyy, hyt, hy1, hxt, hyt, htt, ht1, hx1, hy1, ht1, static_cast<float>(kMax);
  // H is 4x4 and fixed for the whole alignment: factor and invert it once, so an
  // iteration's solve is a matrix-vector product. (LDLT, not the closed-form inverse: H mixes
  // grey-level^2 and gradient^2 scales and is too ill-conditioned for cofactors in float.)
  const Eigen::LDLT<Eigen::Matrix4f> ldlt(H);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return result;
  const Eigen::Matrix4f H_inv = ldlt.solve(Eigen::Matrix4f::Identity());
  if (!H_inv.allFinite()) return result;

  Eigen::Vector2f pos = *px;
  float gain = 1.0f;
  float bias = 0.0f;
  const float half = 0.5f * static_cast<float>(n - 1);
  for (int it = 0; it < config.max_iterations; ++it) {
    const float u0 = pos.x() - half;
    const float v0 = pos.y() - half;
    if (!vision::isInsideForInterpolation(cur, u0, v0) ||
        !vision::isInsideForInterpolation(cur, u0 + static_cast<float>(n - 1), v0 + static_cast<float>(n - 1))) {
      return result;
    }
    const int x0 = static_cast<int>(u0);
    const int y0 = static_cast<int>(v0);
    const float fx = u0 - static_cast<float>(x0);
    const float fy = v0 - static_cast<float>(y0);
    const float w00 = (1.0f - fx) * (1.0f - fy), w01 = fx * (1.0f - fy), w10 = (1.0f - fx) * fy, w11 = fx * fy;
    float b0 = 0.0f, b1 = 0.0f, b2 = 0.0f, b3 = 0.0f;
    float e2 = 0.0f;
    for (int r = 0; r < n; ++r) {
      const std::uint8_t* a = cur.data + (y0 + r) * cur.stride + x0;
      const std::uint8_t* d = a + cur.stride;
      for (int c = 0; c < n; ++c) {
        const int k = r * n + c;
        const float sample = w00 * static_cast<float>(a[c]) + w01 * static_cast<float>(a[c + 1]) +
                             w10 * static_cast<float>(d[c]) + w11 * static_cast<float>(d[c + 1]);
        const float res = sample - gain * tmpl[k] - bias;
        e2 += res * res;
        b0 += res * gx[k];
        b1 += res * gy[k];
        b2 += res * tmpl[k];
        b3 += res;
      }
    }
    const Eigen::Vector4f delta = H_inv * Eigen::Vector4f(b0, b1, b2, b3);
    ++result.iterations;
    result.rms = std::sqrt(e2 / static_cast<float>(n * n));
    if (!delta.allFinite()) return result;
    // The template moved by delta, so the match in `cur` moves the other way.
    pos -= delta.head<2>();
    gain += delta[2];
    bias += delta[3];
    if (delta.head<2>().squaredNorm() < config.converge_px * config.converge_px) {
      result.converged = true;
      break;
    }
  }
  result.gain = gain;
  result.bias = bias;
  *px = pos;
  return result;
}

}  // namespace

Align2DResult align2D(const ImageView8& cur, const float* ref_with_border, int n, const Align2DConfig& config,
                      Eigen::Vector2f* px) {
  switch (n) {
    case 4: return align2DImpl<4>(cur, ref_with_border, config, px);
    case 6: return align2DImpl<6>(cur, ref_with_border, config, px);
    case 8: return align2DImpl<8>(cur, ref_with_border, config, px);
    case 10: return align2DImpl<10>(cur, ref_with_border, config, px);
    case 12: return align2DImpl<12>(cur, ref_with_border, config, px);
    case 16: return align2DImpl<16>(cur, ref_with_border, config, px);
    default: return Align2DResult{};
  }
}

}  // namespace flyvo::frontend
