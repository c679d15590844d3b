#include "verifier.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "flyvo/reloc/pnp.h"
#include "photometric_refiner.h"

namespace flyvo::reloc {

const char* stageReason(int stage) {
  switch (stage) {
    case kStageMatches: return "too few descriptor matches with any candidate keyframe";
    case kStageRansac: return "PnP-RANSAC found too few inliers";
    case kStageRatio: return "inlier ratio too low";
    case kStageRefine: return "pose refinement failed";
    case kStageRefinedInliers: return "too few inliers after refinement";
    case kStageRms: return "reprojection RMS too high";
    case kStageOk: return "ok";
    default: return "no candidate verified";
  }
}

Verifier::Verifier(const RelocaliserConfig& config, const CameraModel& camera, const KeyframeStore& store,
                   GuidedMatcher& matcher)
    : config_(config), camera_(camera), store_(store), matcher_(matcher) {
  const auto qn = static_cast<std::size_t>(config.query_features);
  matches_.resize(qn);
  pnp_.object.resize(qn);
  pnp_.image.resize(qn);
  pnp_.uv.resize(qn);
  pnp_.entry.resize(qn);
  pnp_inliers_.reserve(qn);
  refine_.object.resize(qn);
  refine_.image.resize(qn);
  refine_.uv.resize(qn);
  attempt_uv_.resize(qn);
  attempt_pw_.resize(qn);
}

int Verifier::verify(int slot, double bow_score, const QueryFrame& query, const ImageView8& img, RelocResult* out) {
  *out = RelocResult{};
  out->keyframe_id = store_.slot(slot).id;
  out->bow_score = bow_score;
  int m = putativeMatches(slot, query);
  out->matches = m;
  if (m < config_.min_matches) return kStageMatches;
  SE3 T_c_w;
  if (const int stage = ransac(m, out, &T_c_w); stage != 0) return stage;
  if (config_.guided_keyframes > 0) {
    if (const int stage = guidedRefine(slot, query, &T_c_w, &m, out); stage != 0) return stage;
  }

  // The putative matches stay the inlier ratio's denominator: the refinement only keeps or
  // drops matches and must not make a weak candidate look better supported.
  const int putative = m;
  if (config_.refine_matches) {
    // Too few aligned (a view turned or scaled past what the stored patches allow) leaves the
    // ORB corners to the acceptance, as without refinement. The pose is already within a
    // pixel, so Gauss-Newton in pixels finishes it (and, unlike OpenCV's refinement, allocates
    // nothing). pnp_.image is not read past this point.
    const int n = alignMatches(config_, camera_, store_, img, pnp_, m, T_c_w, &refine_);
    if (n >= config_.min_inliers) {
      refineInPixels(n, &T_c_w);
      std::copy_n(refine_.object.begin(), n, pnp_.object.begin());
      std::copy_n(refine_.uv.begin(), n, pnp_.uv.begin());
      m = n;
    }
  }
  return accept(m, putative, T_c_w, out);
}

int Verifier::putativeMatches(int slot, const QueryFrame& query) {
  const std::size_t base = store_.firstEntry(slot);
  const auto nq = static_cast<std::size_t>(query.size());
  const bool direct = config_.direct_index_level > 0;
  const PnpQuery q{std::span<const OrbDescriptor>(query.feats.descriptors.data(), nq),
                   std::span<const Eigen::Vector2d>(query.uv.data(), nq), direct ? &query.direct : nullptr};
  const PnpCandidate candidate{store_.descriptors(slot), store_.points(slot),
                               direct ? &store_.directIndex(slot) : nullptr};
  const int n_matches = matchDescriptors(q, candidate, config_.max_hamming, config_.ratio_test,
                                         std::span<std::pair<int, int>>(matches_.data(), nq));
  int m = 0;
  for (int i = 0; i < n_matches; ++i) {
    const auto [qi, ci] = matches_[static_cast<std::size_t>(i)];
    if (query.norm_ok[static_cast<std::size_t>(qi)] == 0) continue;
    const auto k = static_cast<std::size_t>(m);
    pnp_.object[k] = store_.point(base + static_cast<std::size_t>(ci));
    pnp_.image[k] = query.norm[static_cast<std::size_t>(qi)];
    pnp_.uv[k] = query.uv[static_cast<std::size_t>(qi)];
    pnp_.entry[k] = static_cast<std::int32_t>(base + static_cast<std::size_t>(ci));
    ++m;
  }
  return m;
}

int Verifier::ransac(int m, RelocResult* out, SE3* T_c_w) {
  // On the z = 1 plane, thresholds scaled by the mean focal length.
  const double focal = 0.5 * (camera_.fx + camera_.fy);
  PnpRansacConfig rc;
  rc.threshold_px = config_.ransac_px;
  rc.iterations = config_.ransac_iterations;
  rc.confidence = config_.ransac_confidence;
  rc.solver = config_.solver;
  const auto n = static_cast<std::size_t>(m);
  PnpRansacResult r;
  // The config and camera were validated by create(), so the call cannot refuse them.
  if (!solvePnpRansac({pnp_.object.data(), n}, {pnp_.image.data(), n}, focal, rc, &pnp_inliers_, &r))
    return kStageRansac;
  const int n_ransac = r.inliers;
  out->inliers = n_ransac;
  if (n_ransac < config_.min_ransac_inliers) return kStageRansac;
  if (static_cast<float>(n_ransac) < config_.min_inlier_ratio * static_cast<float>(m)) return kStageRatio;

  for (int i = 0; i < n_ransac; ++i) {
    const auto k = static_cast<std::size_t>(pnp_inliers_[static_cast<std::size_t>(i)]);
    refine_.object[static_cast<std::size_t>(i)] = pnp_.object[k];
    refine_.image[static_cast<std::size_t>(i)] = pnp_.image[k];
    refine_.uv[static_cast<std::size_t>(i)] = pnp_.uv[k];
  }
  if (!r.pose_valid) return kStageRefine;
  *T_c_w = r.T_c_w;
  if (!refinePose(n_ransac, T_c_w)) return kStageRefine;
  return 0;
}

int Verifier::guidedRefine(int slot, const QueryFrame& query, SE3* T_c_w, int* m, RelocResult* out) {
  // The first pose rests on one keyframe's few matches; the neighbours' points projected
  // with it give several times more, and two rounds of refinement (a loose gate first, for
  // a first pose still off by a few pixels) settle the pose on them.
  *m = matcher_.match(*T_c_w, slot, query, store_, &pnp_);
  out->matches = *m;
  for (const double gate : {2.0 * config_.ransac_px, config_.ransac_px}) {
    const int n = selectWithin(*m, *T_c_w, gate);
    if (n < config_.min_ransac_inliers) {
      out->inliers = n;
      return kStageRefinedInliers;
    }
    if (!refinePose(n, T_c_w)) return kStageRefine;
  }
  return 0;
}

int Verifier::accept(int m, int putative, const SE3& T_c_w, RelocResult* out) {
  // Final inliers and RMS in pixels over all putative matches, against the refined pose.
  const double thr2 = config_.ransac_px * config_.ransac_px;
  int inliers = 0;
  double sum2 = 0.0;
  for (int i = 0; i < m; ++i) {
    Eigen::Vector2d uv;
    if (!camera_.project(T_c_w * pnp_.object[static_cast<std::size_t>(i)], &uv)) continue;
    const double e2 = (uv - pnp_.uv[static_cast<std::size_t>(i)]).squaredNorm();
    if (e2 > thr2) continue;
    attempt_uv_[static_cast<std::size_t>(inliers)] = pnp_.uv[static_cast<std::size_t>(i)];
    attempt_pw_[static_cast<std::size_t>(inliers)] = pnp_.object[static_cast<std::size_t>(i)];
    ++inliers;
    sum2 += e2;
  }
  attempt_n_ = inliers;
  out->inliers = inliers;
  out->rms_px = inliers > 0 ? std::sqrt(sum2 / inliers) : 0.0;
  out->T_w_c = T_c_w.inverse();
  if (inliers < config_.min_inliers) return kStageRefinedInliers;
  if (static_cast<float>(inliers) < config_.min_inlier_ratio * static_cast<float>(putative)) return kStageRatio;
  if (out->rms_px > config_.max_rms_px) return kStageRms;
  out->success = true;
  out->reason = "ok";
  return kStageOk;
}

bool Verifier::refinePose(int n, SE3* T_c_w) {
  const auto k = static_cast<std::size_t>(n);
  if (!refinePnpLm({refine_.object.data(), k}, {refine_.image.data(), k}, T_c_w)) return false;
  // The corners' noise is isotropic in pixels of the image ORB ran on. On a pinhole camera the
  // z = 1 plane is those pixels scaled, so the fit above is already least squares in pixels;
  // on a distorted raw image the plane stretches the rim's pixels and gives the rim's noisier
  // corners the centre's weight, which KidnapOdometry's raw path shows as relocalised poses
  // further off than the same fit in pixels.
  if (camera_.distortion != DistortionModel::kNone) refineInPixels(n, T_c_w);
  return true;
}

void Verifier::refineInPixels(int n, SE3* T_c_w) const {
  const auto cost = [&](const SE3& T, Eigen::Matrix<double, 6, 6>* H, Eigen::Matrix<double, 6, 1>* b) {
    double c = 0.0;
    if (H != nullptr) {
      H->setZero();
      b->setZero();
    }
    for (int i = 0; i < n; ++i) {
      const auto fi = static_cast<std::size_t>(i);
      const Eigen::Vector3d p_c = T * refine_.object[fi];
      Eigen::Vector2d uv;
      Eigen::Matrix<double, 2, 3> J_pi;
      if (!camera_.project(p_c, &uv, H != nullptr ? &J_pi : nullptr)) return std::numeric_limits<double>::infinity();
      const Eigen::Vector2d e = refine_.uv[fi] - uv;
      c += e.squaredNorm();
      if (H == nullptr) continue;
      Eigen::Matrix<double, 3, 6> J_p;
      J_p.leftCols<3>().setIdentity();
      J_p.rightCols<3>() = -hat(p_c);
      const Eigen::Matrix<double, 2, 6> J = J_pi * J_p;
      H->noalias() += J.transpose() * J;
      b->noalias() += J.transpose() * e;
    }
    return c;
  };
  SE3 T = *T_c_w;
  Eigen::Matrix<double, 6, 6> H;
  Eigen::Matrix<double, 6, 1> b;
  double c = cost(T, &H, &b);
  for (int it = 0; it < 5 && std::isfinite(c); ++it) {
    const Eigen::Matrix<double, 6, 1> xi = H.ldlt().solve(b);
    if (!xi.allFinite()) break;
    const SE3 T_new = SE3::exp(xi) * T;
    const double c_new = cost(T_new, nullptr, nullptr);
    if (!(c_new < c)) break;
    T = T_new;
    c = cost(T, &H, &b);
    if (xi.norm() < 1e-10) break;
  }
  *T_c_w = T;
}

int Verifier::selectWithin(int m, const SE3& T_c_w, double thr_px) {
  const double thr2 = thr_px * thr_px;
  int n = 0;
  for (int i = 0; i < m; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    Eigen::Vector2d uv;
    if (!camera_.project(T_c_w * pnp_.object[fi], &uv) || (uv - pnp_.uv[fi]).squaredNorm() > thr2) continue;
    refine_.object[static_cast<std::size_t>(n)] = pnp_.object[fi];
    refine_.image[static_cast<std::size_t>(n)] = pnp_.image[fi];
    refine_.uv[static_cast<std::size_t>(n)] = pnp_.uv[fi];
    ++n;
  }
  return n;
}

}  // namespace flyvo::reloc
