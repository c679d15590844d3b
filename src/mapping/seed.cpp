#include "flyvo/mapping/seed.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "pyramid_level.h"

namespace flyvo::mapping {

namespace {
bool isFinite(double v) { return std::isfinite(v); }
}  // namespace

SeedState updateSeed(const SeedState& s, double x, double tau2) {
  if (!(tau2 > 0.0) || !isFinite(tau2) || !isFinite(x) || !(s.sigma2 > 0.0) || !isFinite(s.sigma2) || !isFinite(s.mu) ||
      !(s.a > 0.0) || !(s.b > 0.0) || !(s.z_range > 0.0)) {
    return s;
  }
  const double norm_var = s.sigma2 + tau2;
  const double norm_scale = std::sqrt(norm_var);
  const double dx = x - s.mu;
  const double gauss = std::exp(-0.5 * dx * dx / norm_var) / (norm_scale * std::sqrt(2.0 * std::numbers::pi));

  // Product of the two Gaussians (the inlier branch of the posterior).
  const double s2 = 1.0 / (1.0 / s.sigma2 + 1.0 / tau2);
  const double m = s2 * (s.mu / s.sigma2 + x / tau2);

  const double ab = s.a + s.b;
  double c1 = s.a / ab * gauss;
  double c2 = s.b / ab / s.z_range;
  const double norm = c1 + c2;
  if (!(norm > 0.0) || !isFinite(norm)) return s;
  c1 /= norm;
  c2 /= norm;

  // First and second moments of the inlier ratio under the posterior.
  const double f = c1 * (s.a + 1.0) / (ab + 1.0) + c2 * s.a / (ab + 1.0);
  const double e =
      c1 * (s.a + 1.0) * (s.a + 2.0) / ((ab + 1.0) * (ab + 2.0)) + c2 * s.a * (s.a + 1.0) / ((ab + 1.0) * (ab + 2.0));

  SeedState out = s;
  const double mu_new = c1 * m + c2 * s.mu;
  out.sigma2 = c1 * (s2 + m * m) + c2 * (s.sigma2 + s.mu * s.mu) - mu_new * mu_new;
  out.mu = mu_new;
  out.a = (e - f) / (f - e / f);
  out.b = out.a * (1.0 - f) / f;
  return out;
}

double computeTau(const SE3& T_ref_cur, const Eigen::Vector3d& f_ref, double z, double px_error_angle) {
  const Eigen::Vector3d& t = T_ref_cur.translation();
  const double t_norm = t.norm();
  const Eigen::Vector3d a = f_ref * z - t;
  const double a_norm = a.norm();
  if (t_norm < 1e-12 || a_norm < 1e-12) return std::numeric_limits<double>::infinity();
  // The triangle (reference centre, current centre, point) by the law of sines, with the
  // angles kept as (cos, sin) pairs from dot and cross products: well conditioned at small
  // angles, and no acos/sin calls per measurement. alpha is at the reference centre, beta at
  // the current one; beta grows by the angle of one pixel of noise.
  const double ca = f_ref.dot(t) / t_norm;
  const double sa = f_ref.cross(t).norm() / t_norm;
  const double cb = -a.dot(t) / (t_norm * a_norm);
  const double sb = a.cross(t).norm() / (t_norm * a_norm);
  const double ce = std::cos(px_error_angle), se = std::sin(px_error_angle);
  const double cb_plus = cb * ce - sb * se;
  const double sb_plus = sb * ce + cb * se;
  // gamma_plus = pi - alpha - beta_plus must stay positive: beta_plus within [0, pi] and below
  // pi - alpha, where cos falls, so cos(beta_plus) > cos(pi - alpha) = -cos(alpha).
  if (!(sb_plus >= 0.0) || !(cb_plus > -ca)) return std::numeric_limits<double>::infinity();
  const double sin_gamma_plus = sa * cb_plus + ca * sb_plus;  // sin(alpha + beta_plus)
  if (!(sin_gamma_plus > 0.0)) return std::numeric_limits<double>::infinity();
  const double z_plus = t_norm * sb_plus / sin_gamma_plus;
  return z_plus - z;
}

double inverseDepthVariance(double z, double tau) {
  const double tau_inv = 0.5 * (1.0 / std::max(1e-7, z - tau) - 1.0 / (z + tau));
  return tau_inv * tau_inv;
}

double pixelErrorAngle(const CameraModel& camera, double pixel_noise) {
  const double focal = 0.5 * (camera.fx + camera.fy);
  return 2.0 * std::atan(pixel_noise / (2.0 * focal));
}

SeedState initialSeedState(double depth_mean, double depth_min) {
  SeedState s;
  s.mu = 1.0 / depth_mean;
  s.z_range = 1.0 / depth_min;
  s.sigma2 = s.z_range * s.z_range / 36.0;
  s.a = 10.0;
  s.b = 10.0;
  return s;
}

bool makeSeed(const CameraModel& camera, FrameId keyframe_id, const SE3& T_w_ref, std::span<const ImageView8> pyramid,
              const SeedPixel& pixel, double depth_mean, double depth_min, Seed* seed) {
  if (pixel.level < 0 || pixel.level >= static_cast<int>(pyramid.size())) return false;
  const ImageView8& img = pyramid[static_cast<std::size_t>(pixel.level)];
  if (img.empty()) return false;
  const Eigen::Vector2d pxl = toLevel(pixel.px, pixel.level);
  constexpr int kHalf = Seed::kRefPatchSize / 2;
  const int x0 = static_cast<int>(std::floor(pxl.x())) - (kHalf - 1);
  const int y0 = static_cast<int>(std::floor(pxl.y())) - (kHalf - 1);
  if (x0 < 0 || y0 < 0 || x0 + Seed::kRefPatchSize > img.width || y0 + Seed::kRefPatchSize > img.height) {
    return false;
  }
  Eigen::Vector3d f, f_right, f_down;
  const double half_px = Seed::kRayOffsetPx * static_cast<double>(1 << pixel.level);
  if (!camera.unproject(pixel.px, &f) || !camera.unproject(pixel.px + Eigen::Vector2d(half_px, 0.0), &f_right) ||
      !camera.unproject(pixel.px + Eigen::Vector2d(0.0, half_px), &f_down) || !(f_right.z() > 1e-9) ||
      !(f_down.z() > 1e-9)) {
    return false;
  }

  seed->n_right = f_right / f_right.z();
  seed->n_down = f_down / f_down.z();
  seed->state = initialSeedState(depth_mean, depth_min);
  seed->ref_keyframe_id = keyframe_id;
  seed->T_w_ref = T_w_ref;
  seed->f_ref = f.normalized();
  seed->px_ref = pixel.px;
  seed->level = pixel.level;
  seed->n_updates = 0;
  for (int r = 0; r < Seed::kRefPatchSize; ++r) {
    const std::uint8_t* src = img.row(y0 + r) + x0;
    std::copy(src, src + Seed::kRefPatchSize, seed->ref_patch.data() + r * Seed::kRefPatchSize);
  }
  seed->patch_center = Eigen::Vector2f(static_cast<float>(pxl.x() - x0), static_cast<float>(pxl.y() - y0));
  return true;
}

}  // namespace flyvo::mapping
