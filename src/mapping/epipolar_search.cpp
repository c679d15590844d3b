#include "flyvo/mapping/epipolar_search.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"
#include "flyvo/vision/patch.h"
#include "pyramid_level.h"

namespace flyvo::mapping {

namespace {

constexpr int kPatch = 8;  // ZMSSD / refinement patch edge
constexpr int kPatchArea = kPatch * kPatch;
constexpr int kBorderPatch = kPatch + 2;  // one extra ring for the template gradients
static_assert(kPatch == 8 && kPatchArea == SearchTemplate::kArea,
              "the search uses the 8x8 kernels vision::patchSums8x8 and vision::blockSums8x8");
constexpr float kPatchHalf = 0.5f * static_cast<float>(kPatch - 1);  // offsets -3.5..3.5
// Largest distance (level-0 px) of a distorted epipolar segment's midpoint from its chord for
// which the samples are interpolated along the chord instead of projected one by one.
constexpr double kStraightEpipolarPx = 0.05;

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
  // In the order of the enumerators.
  static constexpr std::array<const char*, 8> kNames = {"found",
                                                        "not visible",
                                                        "low baseline",
                                                        "epipolar segment too long",
                                                        "affine warp failed",
                                                        "no match",
                                                        "sub-pixel refinement failed",
                                                        "triangulation failed"};
  static_assert(static_cast<std::size_t>(SearchResult::kTriangulationFailed) + 1 == kNames.size());
  const auto i = static_cast<std::size_t>(r);
  return i < kNames.size() ? kNames[i] : "unknown";
}

// The seed's inverse-depth interval in the current camera: its ends on the z = 1 plane and
// their level-0 pixels.
struct EpipolarSearch::Segment {
  SE3 T_cur_ref;
  double depth_est = 0.0;  // 1 / mu, m
  Eigen::Vector2d nA = Eigen::Vector2d::Zero(), nB = Eigen::Vector2d::Zero();
  Eigen::Vector2d pxA = Eigen::Vector2d::Zero(), pxB = Eigen::Vector2d::Zero();
  double length0 = 0.0;  // level-0 pixels
};

// The segment's samples at the search level: equally spaced on the z = 1 plane.
struct EpipolarSearch::Samples {
  int n_steps = 1;
  Eigen::Vector2d nA = Eigen::Vector2d::Zero(), step = Eigen::Vector2d::Zero();
  // Straight (to a small fraction of a pixel): sample i is at pxA + i step_px, no projection.
  bool straight = true;
  Eigen::Vector2d pxA = Eigen::Vector2d::Zero(), step_px = Eigen::Vector2d::Zero();
};

// The best integer position of the scan: the patch's top-left pixel at the search level.
struct EpipolarSearch::Best {
  std::int64_t zmssd_n = std::numeric_limits<std::int64_t>::max();  // ZMSSD * kPatchArea
  int x0 = 0, y0 = 0;
  int sample = -1;  // -1: no sample had its patch inside the image
  std::int32_t sum_cur = 0;
};

EpipolarSearch::EpipolarSearch(const DepthFilterConfig& config, const CameraModel& camera)
    : config_(config), camera_(camera), camera_f_(vision::CameraF::fromModel(camera)) {}

SearchResult EpipolarSearch::find(const Seed& seed, std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                                  EpipolarMatch* match, SearchTemplate* reuse) const {
  Segment seg;
  if (const SearchResult r = projectSegment(seed, T_w_cur, &seg); r != SearchResult::kFound) return r;
  SearchTemplate local;
  SearchTemplate& t = reuse != nullptr ? *reuse : local;
  const int n_levels = static_cast<int>(pyramid.size());
  if (const SearchResult r = prepareTemplate(seed, seg, n_levels, &t, &match->template_reused);
      r != SearchResult::kFound) {
    return r;
  }
  const int level = t.level;
  const ImageView8& img = pyramid[static_cast<std::size_t>(level)];
  const Samples line = samplesAt(seg, level);
  Best best;
  if (!scan(t, img, line, &best)) return SearchResult::kNotVisible;
  match->zmssd = static_cast<double>(best.zmssd_n) / kPatchArea;
  if (match->zmssd > config_.zmssd_threshold_per_pixel * kPatchArea) return SearchResult::kNoMatch;
  Eigen::Vector2d u;
  if (!refine(t, img, lineDirection(seg, line, best.sample), best, &u)) return SearchResult::kRefineFailed;
  match->search_level = level;
  match->px_cur = fromLevel(u, level);
  return triangulate(seed, seg, match);
}

SearchResult EpipolarSearch::projectSegment(const Seed& seed, const SE3& T_w_cur, Segment* seg) const {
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
  seg->T_cur_ref = T_cur_ref;
  seg->depth_est = depth_est;
  seg->nA = pA.head<2>() / pA.z();
  seg->nB = pB.head<2>() / pB.z();
  if (!projectPlane(camera_f_, seg->nA, &seg->pxA) || !projectPlane(camera_f_, seg->nB, &seg->pxB)) {
    return SearchResult::kNotVisible;
  }
  seg->length0 = (seg->pxB - seg->pxA).norm();
  if (seg->length0 > config_.max_epipolar_length_px) return SearchResult::kTooLong;
  return SearchResult::kFound;
}

SearchResult EpipolarSearch::prepareTemplate(const Seed& seed, const Segment& seg, int n_levels, SearchTemplate* t,
                                             bool* reused) const {
  Eigen::Matrix2d A_cur_ref;
  const double half_px = Seed::kRayOffsetPx * static_cast<double>(1 << seed.level);
  if (!affineWarp(camera_f_, seed, seg.depth_est, seg.T_cur_ref, half_px, &A_cur_ref)) {
    return SearchResult::kWarpFailed;
  }
  // A_cur_ref above maps ref level-0 offsets; per ref-level pixel it is scaled by 2^level.
  const int max_level = std::min(config_.max_search_level, n_levels - 1);
  if (max_level < 0) return SearchResult::kNotVisible;
  const int level = vision::bestSearchLevel(A_cur_ref * static_cast<double>(1 << seed.level), max_level);
  if (std::abs(A_cur_ref.determinant()) < 1e-8) return SearchResult::kWarpFailed;
  // Target offsets at the search level -> source offsets at the seed's level.
  const Eigen::Matrix2f A_ref_cur = (A_cur_ref.inverse() * std::ldexp(1.0, level - seed.level)).cast<float>();
  const bool reusable = t->level == level && (t->A_ref_cur - A_ref_cur).cwiseAbs().maxCoeff() <=
                                                 static_cast<float>(config_.template_reuse_tolerance);
  if (!reusable && !buildTemplate(seed, A_ref_cur, level, t)) {
    t->level = -1;
    return SearchResult::kWarpFailed;
  }
  *reused = reusable;
  return SearchResult::kFound;
}

EpipolarSearch::Samples EpipolarSearch::samplesAt(const Segment& seg, int level) const {
  Samples line;
  const double length_l = seg.length0 / static_cast<double>(1 << level);
  line.n_steps = std::max(1, static_cast<int>(std::ceil(length_l / config_.epipolar_step_px)));
  line.nA = seg.nA;
  line.step = (seg.nB - seg.nA) / static_cast<double>(line.n_steps);
  // Samples are equally spaced on the z = 1 plane. A pinhole camera maps them to equally
  // spaced pixels; a distorted one does too, to within a small fraction of a pixel, on a
  // segment whose midpoint lies on its chord. Only a visibly curved one is projected sample by
  // sample.
  line.straight = camera_.distortion == DistortionModel::kNone;
  if (!line.straight) {
    Eigen::Vector2d px_mid;
    const Eigen::Vector2d n_mid = 0.5 * (seg.nA + seg.nB);
    line.straight = projectPlane(camera_f_, n_mid, &px_mid) &&
                    (px_mid - 0.5 * (seg.pxA + seg.pxB)).squaredNorm() < kStraightEpipolarPx * kStraightEpipolarPx;
  }
  line.pxA = seg.pxA;
  line.step_px = (seg.pxB - seg.pxA) / static_cast<double>(line.n_steps);
  return line;
}

bool EpipolarSearch::sampleAt(const Samples& line, int i, Eigen::Vector2d* px0) const {
  if (line.straight) {
    *px0 = line.pxA + static_cast<double>(i) * line.step_px;
    return true;
  }
  return projectPlane(camera_f_, line.nA + static_cast<double>(i) * line.step, px0);
}

bool EpipolarSearch::scan(const SearchTemplate& t, const ImageView8& img, const Samples& line, Best* best) const {
  int last_x0 = std::numeric_limits<int>::min(), last_y0 = 0;
  for (int i = 0; i <= line.n_steps; ++i) {
    Eigen::Vector2d px0;
    if (!sampleAt(line, i, &px0)) continue;
    const Eigen::Vector2d pxl = toLevel(px0, t.level);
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
    const std::int64_t diff = t.sum_ref - sum_cur;
    const std::int64_t zmssd_n =
        kPatchArea * (static_cast<std::int64_t>(t.sumsq_ref) - 2 * static_cast<std::int64_t>(sum_cross) + sumsq_cur) -
        diff * diff;
    if (zmssd_n < best->zmssd_n) *best = Best{zmssd_n, x0, y0, i, sum_cur};
  }
  return best->sample >= 0;
}

Eigen::Vector2d EpipolarSearch::lineDirection(const Segment& seg, const Samples& line, int sample) const {
  // Local direction of the (possibly curved) epipolar line at the best sample.
  Eigen::Vector2d dir = seg.pxB - seg.pxA;
  if (!line.straight) {
    Eigen::Vector2d q0, q1;
    if (sampleAt(line, std::max(0, sample - 1), &q0) && sampleAt(line, std::min(line.n_steps, sample + 1), &q1)) {
      dir = q1 - q0;
    }
    if (dir.norm() < 1e-9) dir = seg.pxB - seg.pxA;
  }
  if (dir.norm() < 1e-9) dir = Eigen::Vector2d::UnitX();  // a point-like segment: refine along u
  dir.normalize();
  return dir;
}

bool EpipolarSearch::refine(const SearchTemplate& t, const ImageView8& img, const Eigen::Vector2d& dir,
                            const Best& best, Eigen::Vector2d* u_out) const {
  // 1-D inverse-compositional refinement along the line with an intensity offset: the
  // template Jacobian [dT/dt, 1] is fixed, so the 2x2 Hessian is inverted once.
  std::array<float, kPatchArea> grad{};
  const vision::DirectionalGradient dg = vision::directionalGradient(
      t.gx.data(), t.gy.data(), kPatchArea, static_cast<float>(dir.x()), static_cast<float>(dir.y()), grad.data());
  const double h00 = static_cast<double>(dg.gg), h01 = static_cast<double>(dg.g);
  const double det = h00 * kPatchArea - h01 * h01;
  if (!(det > 1e-6)) return false;  // no texture along the line
  // The residual moments sum (I - T - bias) grad and sum (I - T - bias) split into the image's
  // sums, which vision::blockSums8x8 gives for every fraction of one integer cell, and the
  // template's, fixed for the search: iterations on the same cell read no pixels.
  const double sum_tmpl_grad = t.sum_tmpl_gx * static_cast<double>(static_cast<float>(dir.x())) +
                               t.sum_tmpl_gy * static_cast<double>(static_cast<float>(dir.y()));
  vision::BlockSums8 cell;
  int cell_x = std::numeric_limits<int>::min(), cell_y = 0;
  const Eigen::Vector2d start(best.x0 + kPatchHalf, best.y0 + kPatchHalf);
  Eigen::Vector2d u = start;
  double bias = static_cast<double>(best.sum_cur - t.sum_ref) / kPatchArea;
  bool converged = false;
  for (int it = 0; it < config_.subpixel_iterations; ++it) {
    const float u0 = static_cast<float>(u.x()) - kPatchHalf;
    const float v0 = static_cast<float>(u.y()) - kPatchHalf;
    if (!vision::isInsideForInterpolation(img, u0, v0) ||
        !vision::isInsideForInterpolation(img, u0 + kPatch - 1, v0 + kPatch - 1)) {
      return false;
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
  if (!converged || (u - start).norm() > 1.5) return false;
  *u_out = u;
  return true;
}

SearchResult EpipolarSearch::triangulate(const Seed& seed, const Segment& seg, EpipolarMatch* match) const {
  // The match lies on the segment (the refinement runs along it): its fraction of the way
  // from pxA to pxB starts the unprojection.
  const Eigen::Vector2d chord = seg.pxB - seg.pxA;
  const double along = chord.squaredNorm() > 1e-12 ? (match->px_cur - seg.pxA).dot(chord) / chord.squaredNorm() : 0.0;
  Eigen::Vector3d f_cur;
  if (!unprojectNear(camera_f_, camera_, match->px_cur, seg.nA + along * (seg.nB - seg.nA), &f_cur)) {
    return SearchResult::kTriangulationFailed;
  }
  if (!triangulateDepth(seg.T_cur_ref, seed.f_ref, f_cur.normalized(), &match->depth)) {
    return SearchResult::kTriangulationFailed;
  }
  return SearchResult::kFound;
}

}  // namespace flyvo::mapping
