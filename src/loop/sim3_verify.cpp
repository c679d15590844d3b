#include "sim3_verify.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace flyvo::loop {
namespace {

using PointsN = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, Sim3Verifier::kMaxPairs>;

// Eigen's 4x4 result s * R | t as a Sim3; false when degenerate.
bool fromUmeyama(const Eigen::Matrix4d& M, Sim3* S) {
  const double s = std::cbrt(M.topLeftCorner<3, 3>().determinant());
  if (!std::isfinite(s) || s <= 1e-9 || !M.topRightCorner<3, 1>().allFinite()) return false;
  *S = Sim3::fromMatrix(M);
  return true;
}

}  // namespace

Sim3Verifier::Sim3Verifier(const LoopDetectorConfig& config, const CameraModel& camera, const LoopStore& store)
    : config_(config), camera_(camera), store_(store), rng_(0x5eed1u) {
  const auto p = static_cast<std::size_t>(config.max_points_per_keyframe);
  pairs_.resize(p);
  inlier_.resize(p);
  best_inlier_.resize(p);
  q_best_.resize(p);
  q_pair_.resize(p);
  old_claimed_.resize(p);
}

bool Sim3Verifier::reprojects(int slot, const Eigen::Vector3d& p_w, const Eigen::Vector2d& px, double* sq) const {
  const SE3& T_w_c = store_.slot(slot).T_w_c;
  const Eigen::Vector3d p_c = T_w_c.unitQuaternion().conjugate() * (p_w - T_w_c.translation());
  Eigen::Vector2d uv;
  if (p_c.z() <= 0.0 || !camera_.project(p_c, &uv)) return false;
  const double e = (uv - px).squaredNorm();
  *sq = e;
  return e <= config_.ransac_px * config_.ransac_px;
}

int Sim3Verifier::putativeMatches(int q, int c) {
  const auto qd = store_.descriptors(q);
  const auto cd = store_.descriptors(c);
  std::fill(old_claimed_.begin(), old_claimed_.begin() + static_cast<std::ptrdiff_t>(cd.size()), -1);
  // Each old point goes to the query point nearest to it in Hamming distance (one-to-one).
  for (std::size_t i = 0; i < qd.size(); ++i) {
    // 257: one more than any 256-bit distance, so a single candidate still meets the ratio test.
    reloc::Best2 b{.best = 257, .second = 257};
    for (std::size_t j = 0; j < cd.size(); ++j) b.offer(reloc::hammingDistance(qd[i], cd[j]), static_cast<int>(j));
    q_best_[i] = -1;
    if (b.index < 0 || b.best > config_.max_hamming ||
        static_cast<float>(b.best) >= config_.ratio_test * static_cast<float>(b.second))
      continue;
    q_best_[i] = b.best;
    int& claim = old_claimed_[static_cast<std::size_t>(b.index)];
    if (claim < 0 || b.best < q_best_[static_cast<std::size_t>(claim)]) {
      if (claim >= 0) q_best_[static_cast<std::size_t>(claim)] = -1;
      claim = static_cast<int>(i);
    } else {
      q_best_[i] = -1;
    }
  }
  int n = 0;
  for (std::size_t j = 0; j < cd.size(); ++j) {
    const int i = old_claimed_[j];
    if (i >= 0 && q_best_[static_cast<std::size_t>(i)] >= 0)
      pairs_[static_cast<std::size_t>(n++)] = Pair{i, c, static_cast<int>(j)};
  }
  return n;
}

int Sim3Verifier::countInliers(int q, const Sim3& S, int n, double* sq) {
  const Sim3 S_inv = S.inverse();
  const auto qp = store_.points(q);
  const auto qx = store_.pixels(q);
  int inliers = 0;
  double sum = 0.0;
  for (int k = 0; k < n; ++k) {
    const Pair& p = pairs_[static_cast<std::size_t>(k)];
    const auto qi = static_cast<std::size_t>(p.q);
    const auto oj = static_cast<std::size_t>(p.old);
    double e_old = 0.0, e_q = 0.0;
    if (!reprojects(p.old_slot, S * qp[qi], store_.pixels(p.old_slot)[oj], &e_old)) continue;
    if (!reprojects(q, S_inv * store_.points(p.old_slot)[oj], qx[qi], &e_q)) continue;
    inlier_[static_cast<std::size_t>(inliers++)] = k;
    sum += e_old + e_q;
  }
  *sq = sum;
  return inliers;
}

bool Sim3Verifier::ransac(int q, int n, Sim3* S) {
  const auto qp = store_.points(q);
  int best = 0;
  for (int it = 0; it < config_.ransac_iterations; ++it) {
    const int a = static_cast<int>(rng_() % static_cast<unsigned>(n));
    const int b = static_cast<int>(rng_() % static_cast<unsigned>(n));
    const int c = static_cast<int>(rng_() % static_cast<unsigned>(n));
    if (a == b || b == c || a == c) continue;
    Eigen::Matrix3d src, dst;
    const int ids[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      const Pair& p = pairs_[static_cast<std::size_t>(ids[k])];
      src.col(k) = qp[static_cast<std::size_t>(p.q)];
      dst.col(k) = store_.points(p.old_slot)[static_cast<std::size_t>(p.old)];
    }
    // Nearly collinear samples fix no rotation about their line.
    const double area = (src.col(1) - src.col(0)).cross(src.col(2) - src.col(0)).norm();
    const double span = (src.col(1) - src.col(0)).squaredNorm() + (src.col(2) - src.col(0)).squaredNorm();
    if (!(area > 1e-3 * span)) continue;
    Sim3 h;
    if (!fromUmeyama(Eigen::umeyama(src, dst, true), &h)) continue;
    double sq = 0.0;
    const int inl = countInliers(q, h, n, &sq);
    if (inl > best) {
      best = inl;
      *S = h;
      std::copy(inlier_.begin(), inlier_.begin() + inl, best_inlier_.begin());
    }
  }
  if (best < 3) return false;
  std::copy(best_inlier_.begin(), best_inlier_.begin() + best, inlier_.begin());
  Sim3 refit;
  if (fit(best, &refit)) *S = refit;
  return true;
}

int Sim3Verifier::guidedMatches(int q, int c, const Sim3& S) {
  const Sim3 S_inv = S.inverse();
  const SE3 T_c_w = store_.slot(q).T_w_c.inverse();
  const auto qd = store_.descriptors(q);
  const auto qx = store_.pixels(q);
  const double r2 = config_.guided_radius_px * config_.guided_radius_px;
  for (std::size_t i = 0; i < qd.size(); ++i) q_best_[i] = config_.guided_max_hamming + 1;
  for (int off = -config_.neighbour_keyframes; off <= config_.neighbour_keyframes; ++off) {
    const int o = off == 0 ? c : store_.neighbour(c, off);
    if (o < 0 || o == q) continue;
    const auto od = store_.descriptors(o);
    const auto op = store_.points(o);
    for (std::size_t j = 0; j < od.size(); ++j) {
      const Eigen::Vector3d p_c = T_c_w * (S_inv * op[j]);
      Eigen::Vector2d uv;
      if (p_c.z() <= 0.0 || !camera_.project(p_c, &uv)) continue;
      for (std::size_t i = 0; i < qd.size(); ++i) {
        if ((qx[i] - uv).squaredNorm() > r2) continue;
        const int d = reloc::hammingDistance(qd[i], od[j]);
        if (d < q_best_[i]) {
          q_best_[i] = d;
          q_pair_[i] = Pair{static_cast<int>(i), o, static_cast<int>(j)};
        }
      }
    }
  }
  int n = 0;
  for (std::size_t i = 0; i < qd.size(); ++i)
    if (q_best_[i] <= config_.guided_max_hamming) pairs_[static_cast<std::size_t>(n++)] = q_pair_[i];
  return n;
}

bool Sim3Verifier::fit(int n_inliers, Sim3* S) const {
  const int n = std::min(n_inliers, kMaxPairs);
  if (n < 3) return false;
  PointsN src(3, n), dst(3, n);
  for (int k = 0; k < n; ++k) {
    const Pair& p = pairs_[static_cast<std::size_t>(inlier_[static_cast<std::size_t>(k)])];
    src.col(k) = store_.points(q_slot_)[static_cast<std::size_t>(p.q)];
    dst.col(k) = store_.points(p.old_slot)[static_cast<std::size_t>(p.old)];
  }
  return fromUmeyama(Eigen::umeyama(src, dst, true), S);
}

void Sim3Verifier::covariance(int n_inliers, const Sim3& S, int c, LoopResult* out) const {
  // The loop edge S_mc_qc perturbed on the left, exp(xi) * S_mc_qc, xi = [t; w; log s] in the
  // match camera's frame: residuals r = x - y with x the query point moved into the match
  // camera and y the old point there; d r / d xi = [I, -hat(x), x].
  const SE3 T_mc_w = store_.slot(c).T_w_c.inverse();
  Matrix7d H = Matrix7d::Zero();
  double sq = 0.0;
  for (int k = 0; k < n_inliers; ++k) {
    const Pair& p = pairs_[static_cast<std::size_t>(inlier_[static_cast<std::size_t>(k)])];
    const Eigen::Vector3d x = T_mc_w * (S * store_.points(q_slot_)[static_cast<std::size_t>(p.q)]);
    const Eigen::Vector3d y = T_mc_w * store_.points(p.old_slot)[static_cast<std::size_t>(p.old)];
    sq += (x - y).squaredNorm();
    Eigen::Matrix<double, 3, 7> J;
    J.leftCols<3>().setIdentity();
    J.block<3, 3>(0, 3) = -hat(x);
    J.col(6) = x;
    H.noalias() += J.transpose() * J;
  }
  const double var = std::max(sq / std::max(1, 3 * n_inliers - 7), 1e-12);
  const Eigen::FullPivLU<Matrix7d> lu(H);
  if (!lu.isInvertible()) {
    out->covariance.setConstant(std::numeric_limits<double>::infinity());
    out->information.setZero();
    out->translation_sigma = out->rotation_sigma_deg = std::numeric_limits<double>::infinity();
    return;
  }
  out->information = H / var;
  out->covariance = var * lu.inverse();
  const double depth = std::max(1e-9, S.scale() * store_.slot(q_slot_).median_depth);
  out->translation_sigma = std::sqrt(out->covariance.topLeftCorner<3, 3>().trace() / 3.0) / depth;
  out->rotation_sigma_deg = std::sqrt(out->covariance.block<3, 3>(3, 3).trace() / 3.0) * 180.0 / M_PI;
}

bool Sim3Verifier::verify(int q, int c, LoopResult* out) {
  q_slot_ = q;
  out->accepted = false;
  const int m = putativeMatches(q, c);
  out->matches = m;
  if (m < config_.min_matches) {
    out->reason = "too few matches";
    return false;
  }
  Sim3 S;
  if (!ransac(q, m, &S)) {
    out->reason = "RANSAC found no similarity";
    return false;
  }
  // Guided matching over the candidate's neighbours, then the refit on its inliers, twice.
  int n = guidedMatches(q, c, S);
  int inliers = 0;
  double sq = 0.0;
  for (int round = 0; round < 2; ++round) {
    inliers = countInliers(q, S, n, &sq);
    Sim3 refit;
    if (inliers < 3 || !fit(inliers, &refit)) break;
    S = refit;
  }
  inliers = countInliers(q, S, n, &sq);
  out->matches = n;
  out->inliers = inliers;
  out->rms_px = inliers > 0 ? std::sqrt(sq / (2.0 * inliers)) : 0.0;
  out->S_match_query = S;
  if (inliers < config_.min_inliers) {
    out->reason = "too few inliers";
    return false;
  }
  if (static_cast<float>(inliers) < config_.min_inlier_ratio * static_cast<float>(n)) {
    out->reason = "inlier ratio too low";
    return false;
  }
  if (out->rms_px > config_.max_rms_px) {
    out->reason = "reprojection RMS too high";
    return false;
  }
  covariance(inliers, S, c, out);
  if (!(out->translation_sigma <= config_.max_translation_sigma) ||
      !(out->rotation_sigma_deg <= config_.max_rotation_sigma_deg)) {
    out->reason = "similarity too uncertain";
    return false;
  }
  out->accepted = true;
  out->reason = "ok";
  return true;
}

}  // namespace flyvo::loop
