#include "flyvo/vision/feature_align.h"

#include <cmath>

#include <Eigen/Core>

#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"

namespace flyvo::vision {

namespace {

// Inverse of a symmetric positive-definite 4x4 matrix through an unpivoted LDL^T in double
// (stable without pivoting for SPD input); false when a pivot is not positive or the result
// is not finite. Eigen's pivoted LDLT costs several times more at this size.
bool invertSpd4(const Eigen::Matrix4f& H_f, Eigen::Matrix4f* H_inv) {
  const Eigen::Matrix4d H = H_f.cast<double>();
  double L[4][4] = {};
  double d[4];
  for (int j = 0; j < 4; ++j) {
    double dj = H(j, j);
    for (int k = 0; k < j; ++k) dj -= L[j][k] * L[j][k] * d[k];
    if (!(dj > 0.0)) return false;
    d[j] = dj;
    for (int i = j + 1; i < 4; ++i) {
      double lij = H(i, j);
      for (int k = 0; k < j; ++k) lij -= L[i][k] * L[j][k] * d[k];
      L[i][j] = lij / dj;
    }
  }
  // M = L^-1 (unit lower triangular), then H^-1 = M^T D^-1 M.
  double M[4][4] = {};
  for (int j = 0; j < 4; ++j) {
    M[j][j] = 1.0;
    for (int i = j + 1; i < 4; ++i) {
      double m = 0.0;
      for (int k = j; k < i; ++k) m -= L[i][k] * M[k][j];
      M[i][j] = m;
    }
  }
  for (int i = 0; i < 4; ++i) {
    for (int j = i; j < 4; ++j) {
      double v = 0.0;
      for (int k = j; k < 4; ++k) v += M[k][i] * M[k][j] / d[k];
      (*H_inv)(i, j) = static_cast<float>(v);
      (*H_inv)(j, i) = static_cast<float>(v);
    }
  }
  return H_inv->allFinite();
}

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
  // The template, its gradients and the nine Hessian sums in one pass, four lanes at a time
  // (a sequential float sum cannot be vectorised, and these sums are most of the set-up).
  static_assert(kMax % 4 == 0);
  using A4 = Eigen::Array4f;
  A4 sxx = A4::Zero(), sxy = sxx, sxt = sxx, sx1 = sxx, syy = sxx, syt = sxx, sy1 = sxx, stt = sxx, st1 = sxx;
  auto accumulate4 = [&](int k) {
    const A4 ax = Eigen::Map<const A4>(gx + k), ay = Eigen::Map<const A4>(gy + k), at = Eigen::Map<const A4>(tmpl + k);
    sxx += ax * ax;
    sxy += ax * ay;
    sxt += ax * at;
    sx1 += ax;
    syy += ay * ay;
    syt += ay * at;
    sy1 += ay;
    stt += at * at;
    st1 += at;
  };
  if constexpr (n % 4 == 0) {
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; c += 4) {
        const int k = r * n + c;
        const float* p = ref_with_border + (r + 1) * nb + (c + 1);
        using M4 = Eigen::Map<const A4>;
        Eigen::Map<A4>(tmpl + k) = M4(p);
        Eigen::Map<A4>(gx + k) = 0.5f * (M4(p + 1) - M4(p - 1));
        Eigen::Map<A4>(gy + k) = 0.5f * (M4(p + nb) - M4(p - nb));
        accumulate4(k);
      }
    }
  } else {  // rows that are not a multiple of 4: the patch is filled first, then summed
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        const int k = r * n + c;
        const float* p = ref_with_border + (r + 1) * nb + (c + 1);
        tmpl[k] = p[0];
        gx[k] = 0.5f * (p[1] - p[-1]);
        gy[k] = 0.5f * (p[nb] - p[-nb]);
      }
    }
    for (int k = 0; k < kMax; k += 4) accumulate4(k);
  }
  const float hxx = sxx.sum(), hxy = sxy.sum(), hxt = sxt.sum(), hx1 = sx1.sum(), hyy = syy.sum(), hyt = syt.sum(),
              hy1 = sy1.sum(), htt = stt.sum(), ht1 = st1.sum();
  Eigen::Matrix4f H;
  H << hxx, hxy, hxt, hx1, hxy, hyy, hyt, hy1, hxt, hyt, htt, ht1, hx1, hy1, ht1, static_cast<float>(kMax);
  // H is 4x4 and fixed for the whole alignment: invert it once, so an iteration's solve is a
  // matrix-vector product. (A factorisation, not the closed-form inverse: H mixes grey-level^2
  // and gradient^2 scales and is too ill-conditioned for cofactors in float.)
  Eigen::Matrix4f H_inv;
  if (!invertSpd4(H, &H_inv)) return result;

  Eigen::Vector2f pos = *px;
  float gain = 1.0f;
  float bias = 0.0f;
  const float half = 0.5f * static_cast<float>(n - 1);
  for (int it = 0; it < config.max_iterations; ++it) {
    const float u0 = pos.x() - half;
    const float v0 = pos.y() - half;
    if (!isInsideForInterpolation(cur, u0, v0) ||
        !isInsideForInterpolation(cur, u0 + static_cast<float>(n - 1), v0 + static_cast<float>(n - 1))) {
      return result;
    }
    const int x0 = static_cast<int>(u0);
    const int y0 = static_cast<int>(v0);
    const float fx = u0 - static_cast<float>(x0);
    const float fy = v0 - static_cast<float>(y0);
    const AlignMoments m = alignMoments(cur.data + y0 * cur.stride + x0, cur.stride, BilinearWeights::of(fx, fy), n,
                                        tmpl, gx, gy, gain, bias);
    const float e2 = m.e2;
    const float b0 = m.gx, b1 = m.gy, b2 = m.t, b3 = m.one;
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

}  // namespace flyvo::vision
