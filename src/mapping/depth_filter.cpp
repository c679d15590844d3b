#include "flyvo/mapping/depth_filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "flyvo/mapping/depth_filter_params.h"
#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"
#include "flyvo/vision/patch.h"

namespace flyvo::mapping {

namespace {

constexpr int kPatch = 8;                // ZMSSD / refinement patch edge
constexpr int kPatchArea = kPatch * kPatch;
constexpr int kBorderPatch = kPatch + 2;  // one extra ring for the template gradients
static_assert(kPatch == 8 && kPatchArea == SearchTemplate::kArea,
              "the search uses the 8x8 kernels vision::patchSums8x8 and vision::blockSums8x8");
constexpr float kPatchHalf = 0.5f * static_cast<float>(kPatch - 1);  // offsets -3.5..3.5
constexpr double kHalfPatchPx = 4.0;     // finite-difference step of the affine warp, ref level
// Largest distance (level-0 px) of a distorted epipolar segment's midpoint from its chord for
// which the samples are interpolated along the chord instead of projected one by one.
constexpr double kStraightEpipolarPx = 0.05;

bool isFinite(double v) { return std::isfinite(v); }

// Level-0 pixel to level `level` (pyramid convention of vision/interpolate.h), in double.
Eigen::Vector2d toLevel(const Eigen::Vector2d& px0, int level) {
  const double s = 1.0 / static_cast<double>(1 << level);
  return {(px0.x() + 0.5) * s - 0.5, (px0.y() + 0.5) * s - 0.5};
}
Eigen::Vector2d fromLevel(const Eigen::Vector2d& pxl, int level) {
  const double s = static_cast<double>(1 << level);
  return {(pxl.x() + 0.5) * s - 0.5, (pxl.y() + 0.5) * s - 0.5};
}

// A_cur_ref (level-0 ref offsets to level-0 cur offsets) of a fronto-parallel patch at
// `depth` along the seed's ray, through the full camera model so distorted images warp
// correctly; the offset rays were unprojected when the seed was made.
// vision::affineWarpPinhole is the pinhole-only shortcut of the same idea.
bool affineWarp(const vision::CameraF& cam, const Seed& seed, double depth, const SE3& T_cur_ref, double half_px,
                Eigen::Matrix2d* A_cur_ref) {
  const Eigen::Vector3d p_ref = seed.f_ref * depth;
  Eigen::Vector2f c;
  if (!cam.project((T_cur_ref * p_ref).cast<float>(), &c)) return false;
  for (int axis = 0; axis < 2; ++axis) {
    const Eigen::Vector3d p = (axis == 0 ? seed.n_right : seed.n_down) * p_ref.z();
    Eigen::Vector2f uv;
    if (!cam.project((T_cur_ref * p).cast<float>(), &uv)) return false;
    A_cur_ref->col(axis) = (uv - c).cast<double>() / half_px;
  }
  return true;
}

// Level-0 pixel of the z = 1 plane point n, through the float camera.
bool projectPlane(const vision::CameraF& cam, const Eigen::Vector2d& n, Eigen::Vector2d* px) {
  Eigen::Vector2f uv;
  if (!cam.project(Eigen::Vector3f(static_cast<float>(n.x()), static_cast<float>(n.y()), 1.0f), &uv)) return false;
  *px = uv.cast<double>();
  return true;
}

// Warps the seed's reference patch with A_ref_cur (search-level offsets to ref-level offsets)
// into `t`: the 8x8 template, its 8-bit copy and sums, and its gradients.
bool buildTemplate(const Seed& seed, const Eigen::Matrix2f& A_ref_cur, int level, SearchTemplate* t) {
  std::array<float, kBorderPatch * kBorderPatch> border{};
  if (!vision::warpAffinePatch(seed.refPatchView(), A_ref_cur, seed.patch_center, kBorderPatch, border.data())) {
    return false;
  }
  // The integer-position search runs on a rounded 8-bit copy of the template (as SVO does):
  // integer sums are exact and vectorise; the float template serves the sub-pixel step.
  std::int32_t sum_ref = 0;
  std::int32_t sumsq_ref = 0;
  double sum_tmpl = 0.0, sum_tmpl_gx = 0.0, sum_tmpl_gy = 0.0;
  for (int r = 0; r < kPatch; ++r) {
    for (int c = 0; c < kPatch; ++c) {
      const float* b = border.data() + (r + 1) * kBorderPatch + (c + 1);
      const auto k = static_cast<std::size_t>(r * kPatch + c);
      t->tmpl[k] = b[0];
      t->gx[k] = 0.5f * (b[1] - b[-1]);
      t->gy[k] = 0.5f * (b[kBorderPatch] - b[-kBorderPatch]);
      const auto q = static_cast<std::int32_t>(std::clamp(b[0] + 0.5f, 0.0f, 255.0f));
      t->tmpl8[k] = static_cast<std::uint8_t>(q);
      sum_ref += q;
      sumsq_ref += q * q;
      sum_tmpl += static_cast<double>(t->tmpl[k]);
      sum_tmpl_gx += static_cast<double>(t->tmpl[k]) * static_cast<double>(t->gx[k]);
      sum_tmpl_gy += static_cast<double>(t->tmpl[k]) * static_cast<double>(t->gy[k]);
    }
  }
  t->sum_ref = sum_ref;
  t->sumsq_ref = sumsq_ref;
  t->sum_tmpl = sum_tmpl;
  t->sum_tmpl_gx = sum_tmpl_gx;
  t->sum_tmpl_gy = sum_tmpl_gy;
  t->A_ref_cur = A_ref_cur;
  t->level = level;
  return true;
}

// Residual (level-0 px) below which unprojectNear accepts its point: float projection
// rounds to ~1e-4 px at the image edge, and the match itself is good to ~0.03 px.
constexpr float kUnprojectTolPx = 2e-3f;

// The bearing seen at level-0 pixel px, by Newton on the float projection from n, a point of
// the z = 1 plane near the answer (the search segment at the match's fraction: a few steps
// instead of CameraModel's iteration from the distorted point). Falls back to
// CameraModel::unproject when the steps do not converge.
bool unprojectNear(const vision::CameraF& cam_f, const CameraModel& cam, const Eigen::Vector2d& px, Eigen::Vector2d n,
                   Eigen::Vector3d* bearing) {
  const Eigen::Vector2f target = px.cast<float>();
  for (int it = 0; it < 4; ++it) {
    Eigen::Vector2f uv;
    Eigen::Matrix<float, 2, 3> J_uv_p;
    if (!cam_f.projectWithJacobian(Eigen::Vector3f(static_cast<float>(n.x()), static_cast<float>(n.y()), 1.0f), &uv,
                                   &J_uv_p)) {
      break;
    }
    const Eigen::Vector2f e = target - uv;
    if (e.squaredNorm() < kUnprojectTolPx * kUnprojectTolPx) {
      *bearing = Eigen::Vector3d(n.x(), n.y(), 1.0).normalized();
      return true;
    }
    // On the z = 1 plane d(uv)/d(n) is the left block of d(uv)/d(p).
    const Eigen::Matrix2f J_uv_n = J_uv_p.leftCols<2>();
    if (!(std::abs(J_uv_n.determinant()) > 1e-6f)) break;
    n += (J_uv_n.inverse() * e).cast<double>();
  }
  return cam.unproject(px, bearing);
}

// Depth of the reference ray at the point closest to both rays, least squares on
// d_ref * R f_ref - d_cur * f_cur = -t.
bool triangulateDepth(const SE3& T_cur_ref, const Eigen::Vector3d& f_ref, const Eigen::Vector3d& f_cur,
                      double* depth_ref) {
  Eigen::Matrix<double, 3, 2> A;
  A.col(0) = T_cur_ref.unitQuaternion() * f_ref;
  A.col(1) = -f_cur;
  const Eigen::Matrix2d AtA = A.transpose() * A;
  // det = sin^2 of the ray angle for unit bearings: parallel rays give no depth.
  if (AtA.determinant() < 1e-6) return false;
  const Eigen::Vector2d d = AtA.inverse() * (A.transpose() * (-T_cur_ref.translation()));
  if (!(d[0] > 0.0) || !(d[1] > 0.0)) return false;
  *depth_ref = d[0];
  return true;
}

}  // namespace

const char* searchResultName(SearchResult r) {
  switch (r) {
    case SearchResult::kFound: return "found";
    case SearchResult::kNotVisible: return "not visible";
    case SearchResult::kLowBaseline: return "low baseline";
    case SearchResult::kTooLong: return "epipolar segment too long";
    case SearchResult::kWarpFailed: return "affine warp failed";
    case SearchResult::kNoMatch: return "no match";
    case SearchResult::kRefineFailed: return "sub-pixel refinement failed";
    case SearchResult::kTriangulationFailed: return "triangulation failed";
  }
  return "unknown";
}

Status DepthFilterConfig::validate() const { return config::check(*this, "DepthFilterConfig."); }

Result<DepthFilter> DepthFilter::create(const DepthFilterConfig& config, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  if (Status s = camera.validate(); !s) {
    return Status(s.code(), "depth filter camera: " + s.message());
  }
  return DepthFilter(config, camera);
}

DepthFilter::DepthFilter(const DepthFilterConfig& config, const CameraModel& camera)
    : config_(config),
      camera_(camera),
      camera_f_(vision::CameraF::fromModel(camera)),
      px_error_angle_(pixelErrorAngle(camera, config.pixel_noise)) {
  const auto n = static_cast<std::size_t>(config_.capacity);
  slots_.resize(n);
  templates_.resize(n);
  order_.reserve(n);
  free_.reserve(n);
  // Highest slot on top, so slots fill in index order (only matters for cache locality).
  for (std::size_t i = n; i-- > 0;) free_.push_back(static_cast<std::int32_t>(i));
}

SeedState DepthFilter::updateSeed(const SeedState& s, double x, double tau2) {
  if (!(tau2 > 0.0) || !isFinite(tau2) || !isFinite(x) || !(s.sigma2 > 0.0) || !isFinite(s.sigma2) ||
      !isFinite(s.mu) || !(s.a > 0.0) || !(s.b > 0.0) || !(s.z_range > 0.0)) {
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
  const double e = c1 * (s.a + 1.0) * (s.a + 2.0) / ((ab + 1.0) * (ab + 2.0)) +
                   c2 * s.a * (s.a + 1.0) / ((ab + 1.0) * (ab + 2.0));

  SeedState out = s;
  const double mu_new = c1 * m + c2 * s.mu;
  out.sigma2 = c1 * (s2 + m * m) + c2 * (s.sigma2 + s.mu * s.mu) - mu_new * mu_new;
  out.mu = mu_new;
  out.a = (e - f) / (f - e / f);
  out.b = out.a * (1.0 - f) / f;
  return out;
}

double DepthFilter::computeTau(const SE3& T_ref_cur, const Eigen::Vector3d& f_ref, double z,
                               double px_error_angle) {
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

double DepthFilter::inverseDepthVariance(double z, double tau) {
  const double tau_inv = 0.5 * (1.0 / std::max(1e-7, z - tau) - 1.0 / (z + tau));
  return tau_inv * tau_inv;
}

double DepthFilter::pixelErrorAngle(const CameraModel& camera, double pixel_noise) {
  const double focal = 0.5 * (camera.fx + camera.fy);
  return 2.0 * std::atan(pixel_noise / (2.0 * focal));
}

SeedState DepthFilter::initialState(double depth_mean, double depth_min) {
  SeedState s;
  s.mu = 1.0 / depth_mean;
  s.z_range = 1.0 / depth_min;
  s.sigma2 = s.z_range * s.z_range / 36.0;
  s.a = 10.0;
  s.b = 10.0;
  return s;
}

bool DepthFilter::makeSeed(std::int64_t keyframe_id, const SE3& T_w_ref, std::span<const ImageView8> pyramid,
                           const SeedPixel& pixel, double depth_mean, double depth_min, Seed* seed) const {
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
  const double half_px = kHalfPatchPx * static_cast<double>(1 << pixel.level);
  if (!camera_.unproject(pixel.px, &f) || !camera_.unproject(pixel.px + Eigen::Vector2d(half_px, 0.0), &f_right) ||
      !camera_.unproject(pixel.px + Eigen::Vector2d(0.0, half_px), &f_down) || !(f_right.z() > 1e-9) ||
      !(f_down.z() > 1e-9)) {
    return false;
  }

  seed->n_right = f_right / f_right.z();
  seed->n_down = f_down / f_down.z();
  seed->state = initialState(depth_mean, depth_min);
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

SearchResult DepthFilter::findEpipolarMatch(const Seed& seed, std::span<const ImageView8> pyramid,
                                            const SE3& T_w_cur, EpipolarMatch* match, SearchTemplate* reuse) const {
  const SE3 T_cur_ref = T_w_cur.inverse() * seed.T_w_ref;
  const SeedState& s = seed.state;
  const double sigma = std::sqrt(s.sigma2);
  const double depth_est = 1.0 / s.mu;
  if (T_cur_ref.translation().norm() < config_.min_baseline_ratio * depth_est) return SearchResult::kLowBaseline;

  const double d_min = 1.0 / (s.mu + 2.0 * sigma);
  const double d_max = 1.0 / std::max(s.mu - 2.0 * sigma, 1e-7);
  const Eigen::Vector3d pA = T_cur_ref * (seed.f_ref * d_min);
  const Eigen::Vector3d pB = T_cur_ref * (seed.f_ref * d_max);
  const Eigen::Vector3d p_est = T_cur_ref * (seed.f_ref * depth_est);
  if (pA.z() <= 1e-6 || pB.z() <= 1e-6 || p_est.z() <= 1e-6) return SearchResult::kNotVisible;
  Eigen::Vector2d px_est;
  if (!projectPlane(camera_f_, p_est.head<2>() / p_est.z(), &px_est) || !camera_.isInFrame(px_est)) {
    return SearchResult::kNotVisible;
  }
  // The segment runs on the z = 1 plane; every sample is a point of it projected through the
  // camera, so a distorted (curved) epipolar line is followed.
  const Eigen::Vector2d nA = pA.head<2>() / pA.z();
  const Eigen::Vector2d nB = pB.head<2>() / pB.z();
  Eigen::Vector2d pxA, pxB;
  if (!projectPlane(camera_f_, nA, &pxA) || !projectPlane(camera_f_, nB, &pxB)) return SearchResult::kNotVisible;
  const double length0 = (pxB - pxA).norm();
  if (length0 > config_.max_epipolar_length_px) return SearchResult::kTooLong;

  Eigen::Matrix2d A_cur_ref;
  const double half_px = kHalfPatchPx * static_cast<double>(1 << seed.level);
  if (!affineWarp(camera_f_, seed, depth_est, T_cur_ref, half_px, &A_cur_ref)) return SearchResult::kWarpFailed;
  // A_cur_ref above maps ref level-0 offsets; per ref-level pixel it is scaled by 2^level.
  const int max_level = std::min(config_.max_search_level, static_cast<int>(pyramid.size()) - 1);
  if (max_level < 0) return SearchResult::kNotVisible;
  const int level = vision::bestSearchLevel(A_cur_ref * static_cast<double>(1 << seed.level), max_level);
  if (std::abs(A_cur_ref.determinant()) < 1e-8) return SearchResult::kWarpFailed;
  // Target offsets at the search level -> source offsets at the seed's level.
  const Eigen::Matrix2f A_ref_cur = (A_cur_ref.inverse() * std::ldexp(1.0, level - seed.level)).cast<float>();
  SearchTemplate local;
  SearchTemplate& t = reuse != nullptr ? *reuse : local;
  const bool reusable = t.level == level &&
                        (t.A_ref_cur - A_ref_cur).cwiseAbs().maxCoeff() <= static_cast<float>(config_.template_reuse_tolerance);
  if (!reusable && !buildTemplate(seed, A_ref_cur, level, &t)) {
    t.level = -1;
    return SearchResult::kWarpFailed;
  }
  match->template_reused = reusable;
  const std::int32_t sum_ref = t.sum_ref;
  const std::int32_t sumsq_ref = t.sumsq_ref;

  const ImageView8& img = pyramid[static_cast<std::size_t>(level)];
  const double length_l = length0 / static_cast<double>(1 << level);
  const int n_steps = std::max(1, static_cast<int>(std::ceil(length_l / config_.epipolar_step_px)));
  const Eigen::Vector2d step = (nB - nA) / static_cast<double>(n_steps);
  // Samples are equally spaced on the z = 1 plane. A pinhole camera maps them to equally
  // spaced pixels; a distorted one does too, to within a small fraction of a pixel, on a
  // segment whose midpoint lies on its chord. Only a visibly curved one is projected sample by
  // sample.
  bool straight = camera_.distortion == DistortionModel::kNone;
  if (!straight) {
    Eigen::Vector2d px_mid;
    const Eigen::Vector2d n_mid = 0.5 * (nA + nB);
    straight = projectPlane(camera_f_, n_mid, &px_mid) &&
               (px_mid - 0.5 * (pxA + pxB)).squaredNorm() < kStraightEpipolarPx * kStraightEpipolarPx;
  }
  const Eigen::Vector2d step_px = (pxB - pxA) / static_cast<double>(n_steps);
  const auto sampleAt = [&](int i, Eigen::Vector2d* px0) {
    if (straight) {
      *px0 = pxA + static_cast<double>(i) * step_px;
      return true;
    }
    return projectPlane(camera_f_, nA + static_cast<double>(i) * step, px0);
  };

  std::int64_t best = std::numeric_limits<std::int64_t>::max();
  int best_x0 = 0, best_y0 = 0, best_i = -1;
  std::int32_t best_sum_cur = 0;
  int last_x0 = std::numeric_limits<int>::min(), last_y0 = 0;
  for (int i = 0; i <= n_steps; ++i) {
    Eigen::Vector2d px0;
    if (!sampleAt(i, &px0)) continue;
    const Eigen::Vector2d pxl = toLevel(px0, level);
    // The candidate centre sits between pixels (floor(u) + 0.5) so the 8x8 patch needs no
    // interpolation; its top-left pixel is floor(u) - 3.
    const double fx = std::floor(pxl.x()), fy = std::floor(pxl.y());
    if (!(fx > -1e6 && fx < 1e6 && fy > -1e6 && fy < 1e6)) continue;
    const int x0 = static_cast<int>(fx) - 3;
    const int y0 = static_cast<int>(fy) - 3;
    if (x0 == last_x0 && y0 == last_y0) continue;
    last_x0 = x0;
    last_y0 = y0;
    // One pixel of margin for the sub-pixel refinement.
    if (x0 < 1 || y0 < 1 || x0 + kPatch + 1 >= img.width || y0 + kPatch + 1 >= img.height) continue;
    const vision::PatchSums8 sums = vision::patchSums8x8(img.row(y0) + x0, img.stride, t.tmpl8.data());
    const std::int32_t sum_cur = sums.sum, sumsq_cur = sums.sumsq, sum_cross = sums.cross;
    // ZMSSD * N = N sum((r - c)^2) - (sum r - sum c)^2, exact in integers.
    const std::int64_t diff = sum_ref - sum_cur;
    const std::int64_t zmssd_n =
        kPatchArea * (static_cast<std::int64_t>(sumsq_ref) - 2 * static_cast<std::int64_t>(sum_cross) + sumsq_cur) -
        diff * diff;
    if (zmssd_n < best) {
      best = zmssd_n;
      best_x0 = x0;
      best_y0 = y0;
      best_i = i;
      best_sum_cur = sum_cur;
    }
  }
  if (best_i < 0) return SearchResult::kNotVisible;
  match->zmssd = static_cast<double>(best) / kPatchArea;
  if (match->zmssd > config_.zmssd_threshold_per_pixel * kPatchArea) return SearchResult::kNoMatch;

  // Local direction of the (possibly curved) epipolar line at the best sample.
  Eigen::Vector2d dir = pxB - pxA;
  if (!straight) {
    Eigen::Vector2d q0, q1;
    if (sampleAt(std::max(0, best_i - 1), &q0) && sampleAt(std::min(n_steps, best_i + 1), &q1)) dir = q1 - q0;
    if (dir.norm() < 1e-9) dir = pxB - pxA;
  }
  if (dir.norm() < 1e-9) dir = Eigen::Vector2d::UnitX();  // a point-like segment: refine along u
  dir.normalize();

  // 1-D inverse-compositional refinement along the line with an intensity offset: the
  // template Jacobian [dT/dt, 1] is fixed, so the 2x2 Hessian is inverted once.
  std::array<float, kPatchArea> grad{};
  const vision::DirectionalGradient dg = vision::directionalGradient(
      t.gx.data(), t.gy.data(), kPatchArea, static_cast<float>(dir.x()), static_cast<float>(dir.y()), grad.data());
  const double h00 = static_cast<double>(dg.gg), h01 = static_cast<double>(dg.g);
  const double det = h00 * kPatchArea - h01 * h01;
  if (!(det > 1e-6)) return SearchResult::kRefineFailed;  // no texture along the line
  // The residual moments sum (I - T - bias) grad and sum (I - T - bias) split into the image's
  // sums, which vision::blockSums8x8 gives for every fraction of one integer cell, and the
  // template's, fixed for the search: iterations on the same cell read no pixels.
  const double sum_tmpl_grad = t.sum_tmpl_gx * static_cast<double>(static_cast<float>(dir.x())) +
                               t.sum_tmpl_gy * static_cast<double>(static_cast<float>(dir.y()));
  vision::BlockSums8 cell;
  int cell_x = std::numeric_limits<int>::min(), cell_y = 0;
  const Eigen::Vector2d start(best_x0 + kPatchHalf, best_y0 + kPatchHalf);
  Eigen::Vector2d u = start;
  double bias = static_cast<double>(best_sum_cur - sum_ref) / kPatchArea;
  bool converged = false;
  for (int it = 0; it < config_.subpixel_iterations; ++it) {
    const float u0 = static_cast<float>(u.x()) - kPatchHalf;
    const float v0 = static_cast<float>(u.y()) - kPatchHalf;
    if (!vision::isInsideForInterpolation(img, u0, v0) ||
        !vision::isInsideForInterpolation(img, u0 + kPatch - 1, v0 + kPatch - 1)) {
      return SearchResult::kRefineFailed;
    }
    const int xi = static_cast<int>(u0), yi = static_cast<int>(v0);  // u0, v0 >= 0 (checked)
    if (xi != cell_x || yi != cell_y) {
      cell = vision::blockSums8x8(img.row(yi) + xi, img.stride, grad.data());
      cell_x = xi;
      cell_y = yi;
    }
    const double fx = static_cast<double>(u0 - static_cast<float>(xi));
    const double fy = static_cast<double>(v0 - static_cast<float>(yi));
    const double w[4] = {(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy};
    double sum_img_grad = 0.0, sum_img = 0.0;
    for (int k = 0; k < 4; ++k) {
      sum_img_grad += w[k] * static_cast<double>(cell.weighted[k]);
      sum_img += w[k] * static_cast<double>(cell.plain[k]);
    }
    const double jg = sum_img_grad - sum_tmpl_grad - bias * h01;
    const double je = sum_img - t.sum_tmpl - bias * kPatchArea;
    const double d_t = (kPatchArea * jg - h01 * je) / det;
    const double d_b = (h00 * je - h01 * jg) / det;
    u -= d_t * dir;
    bias += d_b;
    if (std::abs(d_t) < config_.subpixel_convergence_px) {
      converged = true;
      break;
    }
  }
  // A refinement that wanders beyond the integer cell it started from found another minimum.
  if (!converged || (u - start).norm() > 1.5) return SearchResult::kRefineFailed;

  match->search_level = level;
  match->px_cur = fromLevel(u, level);
  // The match lies on the segment (the refinement runs along it): its fraction of the way
  // from pxA to pxB starts the unprojection.
  const Eigen::Vector2d chord = pxB - pxA;
  const double along = chord.squaredNorm() > 1e-12 ? (match->px_cur - pxA).dot(chord) / chord.squaredNorm() : 0.0;
  Eigen::Vector3d f_cur;
  if (!unprojectNear(camera_f_, camera_, match->px_cur, nA + along * (nB - nA), &f_cur)) {
    return SearchResult::kTriangulationFailed;
  }
  if (!triangulateDepth(T_cur_ref, seed.f_ref, f_cur.normalized(), &match->depth)) {
    return SearchResult::kTriangulationFailed;
  }
  return SearchResult::kFound;
}

bool DepthFilter::isConverged(const SeedState& s) const {
  return std::sqrt(s.sigma2) < s.z_range / config_.convergence_ratio &&
         s.inlierRatio() > config_.min_converged_inlier_ratio;
}

void DepthFilter::dropOldest(int count) {
  count = std::min(count, static_cast<int>(order_.size()));
  for (int i = 0; i < count; ++i) free_.push_back(order_[static_cast<std::size_t>(i)]);
  std::copy(order_.begin() + count, order_.end(), order_.begin());
  order_.resize(order_.size() - static_cast<std::size_t>(count));
  stats_.dropped_full += static_cast<std::uint64_t>(count);
}

Result<int> DepthFilter::addKeyframe(std::int64_t keyframe_id, const SE3& T_w_kf, std::span<const ImageView8> pyramid,
                                     std::span<const SeedPixel> pixels, double depth_mean, double depth_min) {
  if (pyramid.empty() || pyramid[0].empty()) {
    return Status(Errc::kInvalid, "depth filter addKeyframe(" + std::to_string(keyframe_id) + "): empty pyramid");
  }
  if (!(depth_mean > 0.0) || !(depth_min > 0.0) || !isFinite(depth_mean) || !isFinite(depth_min)) {
    return Status(Errc::kInvalid, "depth filter addKeyframe(" + std::to_string(keyframe_id) +
                                      "): depth_mean and depth_min must be finite and > 0, got " +
                                      std::to_string(depth_mean) + ", " + std::to_string(depth_min));
  }
  std::size_t n = pixels.size();
  if (n > static_cast<std::size_t>(config_.capacity)) {
    stats_.dropped_full += n - static_cast<std::size_t>(config_.capacity);
    n = static_cast<std::size_t>(config_.capacity);
  }
  const int room = static_cast<int>(free_.size());
  if (static_cast<int>(n) > room) dropOldest(static_cast<int>(n) - room);
  int added = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t slot = free_.back();
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    if (!makeSeed(keyframe_id, T_w_kf, pyramid, pixels[i], depth_mean, depth_min, &seed)) {
      ++stats_.rejected_pixels;
      continue;
    }
    free_.pop_back();
    templates_[static_cast<std::size_t>(slot)].level = -1;
    seed.id = next_seed_id_++;
    order_.push_back(slot);
    ++added;
  }
  stats_.seeds_added += static_cast<std::uint64_t>(added);
  return added;
}

Result<UpdateSummary> DepthFilter::update(std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                                          std::span<ConvergedPoint> converged) {
  if (pyramid.empty() || pyramid[0].empty()) return Status(Errc::kInvalid, "depth filter update: empty pyramid");
  UpdateSummary summary;
  std::size_t write = 0;
  for (std::size_t read = 0; read < order_.size(); ++read) {
    const std::int32_t slot = order_[read];
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    EpipolarMatch match;
    const SearchResult r = findEpipolarMatch(seed, pyramid, T_w_cur, &match, &templates_[static_cast<std::size_t>(slot)]);
    if (match.template_reused) ++stats_.templates_reused;
    switch (r) {
      case SearchResult::kFound: {
        const SE3 T_ref_cur = seed.T_w_ref.inverse() * T_w_cur;
        const double tau = computeTau(T_ref_cur, seed.f_ref, match.depth, px_error_angle_);
        const double tau2 = inverseDepthVariance(match.depth, tau);
        seed.state = updateSeed(seed.state, 1.0 / match.depth, tau2);
        ++seed.n_updates;
        ++stats_.measurements;
        ++summary.measured;
        break;
      }
      case SearchResult::kNoMatch:
      case SearchResult::kRefineFailed:
      case SearchResult::kTriangulationFailed:
        // Visible but not found where the model expects it: evidence of an outlier (SVO).
        seed.state.b += 1.0;
        ++stats_.search_failures;
        ++summary.failed;
        break;
      case SearchResult::kLowBaseline: ++stats_.skipped_low_baseline; break;
      case SearchResult::kNotVisible:
      case SearchResult::kTooLong:
      case SearchResult::kWarpFailed: ++stats_.skipped_not_visible; break;
    }

    const SeedState& st = seed.state;
    bool remove = false;
    if (!isFinite(st.mu) || !(st.mu > 0.0) || !isFinite(st.sigma2) || !(st.sigma2 > 0.0)) {
      ++stats_.removed_diverged;
      ++summary.removed;
      remove = true;
    } else if (st.inlierRatio() < config_.min_inlier_ratio) {
      ++stats_.removed_outlier;
      ++summary.removed;
      remove = true;
    } else if (isConverged(st)) {
      if (static_cast<std::size_t>(summary.converged_written) < converged.size()) {
        ConvergedPoint& out = converged[static_cast<std::size_t>(summary.converged_written++)];
        out.depth_ref = 1.0 / st.mu;
        out.p_w = seed.T_w_ref * (seed.f_ref * out.depth_ref);
        out.ref_keyframe_id = seed.ref_keyframe_id;
        out.px_ref = seed.px_ref;
        out.f_ref = seed.f_ref;
        out.level = seed.level;
        out.sigma_inv_depth = std::sqrt(st.sigma2);
        out.seed_id = seed.id;
        ++stats_.converged;
        remove = true;
      } else {
        ++stats_.handout_deferred;
      }
    }
    if (remove) {
      free_.push_back(slot);
    } else {
      order_[write++] = slot;
    }
  }
  order_.resize(write);
  return summary;
}

template <typename Pred>
int DepthFilter::removeSeedsIf(Pred&& drop) {
  std::size_t write = 0;
  int removed = 0;
  for (std::size_t read = 0; read < order_.size(); ++read) {
    const std::int32_t slot = order_[read];
    if (drop(slots_[static_cast<std::size_t>(slot)])) {
      free_.push_back(slot);
      ++removed;
    } else {
      order_[write++] = slot;
    }
  }
  order_.resize(write);
  stats_.removed_keyframe += static_cast<std::uint64_t>(removed);
  return removed;
}

int DepthFilter::removeKeyframe(std::int64_t keyframe_id) {
  return removeSeedsIf([&](const Seed& seed) { return seed.ref_keyframe_id == keyframe_id; });
}

int DepthFilter::retainKeyframes(std::span<const std::int64_t> keyframe_ids) {
  return removeSeedsIf([&](const Seed& seed) {
    return std::find(keyframe_ids.begin(), keyframe_ids.end(), seed.ref_keyframe_id) == keyframe_ids.end();
  });
}

int DepthFilter::setKeyframePose(std::int64_t keyframe_id, const SE3& T_w_kf) {
  int moved = 0;
  for (const std::int32_t slot : order_) {
    Seed& seed = slots_[static_cast<std::size_t>(slot)];
    if (seed.ref_keyframe_id == keyframe_id) {
      seed.T_w_ref = T_w_kf;
      ++moved;
    }
  }
  return moved;
}

}  // namespace flyvo::mapping
