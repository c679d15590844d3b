#include "flyvo/reloc/pnp.h"

#include <algorithm>
#include <limits>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace flyvo::reloc {
namespace {

// OpenCV reads the caller's buffers in place: Eigen's Vector3d/Vector2d are packed doubles,
// the layout of CV_64FC3/CV_64FC2. The inputs are only read.
cv::Mat pointsMat(std::span<const Eigen::Vector3d> p) {
  return {static_cast<int>(p.size()), 1, CV_64FC3, const_cast<Eigen::Vector3d*>(p.data())};
}
cv::Mat planeMat(std::span<const Eigen::Vector2d> xy) {
  return {static_cast<int>(xy.size()), 1, CV_64FC2, const_cast<Eigen::Vector2d*>(xy.data())};
}

bool rotationFromRodrigues(const cv::Vec3d& rvec, Eigen::Matrix3d* R_c_w) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) (*R_c_w)(r, c) = R(r, c);
  return R_c_w->allFinite();
}

}  // namespace

Status PnpRansacConfig::validate() const {
  if (!(threshold_px > 0.0)) return {Errc::kInvalid, "pnp threshold_px must be > 0"};
  if (iterations < 1) return {Errc::kInvalid, "pnp iterations must be >= 1"};
  if (!(confidence > 0.0 && confidence < 1.0)) return {Errc::kInvalid, "pnp confidence must be in (0, 1)"};
  return Status::ok();
}

int matchDescriptors(const PnpQuery& query, const PnpCandidate& candidate, int max_hamming, float ratio,
                     std::span<std::pair<int, int>> out) {
  const int nq = static_cast<int>(query.descriptors.size());
  const int nc = static_cast<int>(candidate.descriptors.size());
  int n = 0;
  auto accept = [&](int qi, const Best2& b) {
    if (b.index < 0 || b.best > max_hamming) return;
    // The ratio test on integer distances; a lone candidate (no second) passes.
    if (b.second != std::numeric_limits<int>::max() &&
        !(static_cast<float>(b.best) < ratio * static_cast<float>(b.second)))
      return;
    if (n < static_cast<int>(out.size())) out[static_cast<std::size_t>(n++)] = {qi, b.index};
  };
  const FeatureVector* fq = query.direct_index;
  const FeatureVector* fc = candidate.direct_index;
  if (fq != nullptr && fc != nullptr && fq->level() == fc->level() && fq->size() == nq && fc->size() == nc) {
    // Only features under the same vocabulary node are compared (both runs sorted by node).
    int i = 0, j = 0;
    while (i < fq->size() && j < fc->size()) {
      const NodeId a = (*fq)[i].node, b = (*fc)[j].node;
      if (a < b) {
        ++i;
      } else if (b < a) {
        ++j;
      } else {
        int i_end = i, j_end = j;
        while (i_end < fq->size() && (*fq)[i_end].node == a) ++i_end;
        while (j_end < fc->size() && (*fc)[j_end].node == a) ++j_end;
        for (int x = i; x < i_end; ++x) {
          const int qi = static_cast<int>((*fq)[x].feature);
          Best2 b2;
          for (int y = j; y < j_end; ++y) {
            const int ci = static_cast<int>((*fc)[y].feature);
            b2.offer(hammingDistance(query.descriptors[static_cast<std::size_t>(qi)],
                                     candidate.descriptors[static_cast<std::size_t>(ci)]),
                     ci);
          }
          accept(qi, b2);
        }
        i = i_end;
        j = j_end;
      }
    }
  } else {
    for (int qi = 0; qi < nq; ++qi) {
      Best2 b2;
      for (int ci = 0; ci < nc; ++ci)
        b2.offer(hammingDistance(query.descriptors[static_cast<std::size_t>(qi)],
                                 candidate.descriptors[static_cast<std::size_t>(ci)]),
                 ci);
      accept(qi, b2);
    }
  }
  // One-to-one: when several query features chose the same point, keep the closest.
  std::sort(out.begin(), out.begin() + n, [&](const std::pair<int, int>& a, const std::pair<int, int>& b) {
    if (a.second != b.second) return a.second < b.second;
    const int da = hammingDistance(query.descriptors[static_cast<std::size_t>(a.first)],
                                   candidate.descriptors[static_cast<std::size_t>(a.second)]);
    const int db = hammingDistance(query.descriptors[static_cast<std::size_t>(b.first)],
                                   candidate.descriptors[static_cast<std::size_t>(b.second)]);
    return da != db ? da < db : a.first < b.first;
  });
  int m = 0;
  for (int i = 0; i < n; ++i) {
    if (m > 0 && out[static_cast<std::size_t>(m - 1)].second == out[static_cast<std::size_t>(i)].second) continue;
    out[static_cast<std::size_t>(m++)] = out[static_cast<std::size_t>(i)];
  }
  return m;
}

Status solvePnpRansac(std::span<const Eigen::Vector3d> p_w, std::span<const Eigen::Vector2d> xy, double focal_px,
                      const PnpRansacConfig& config, std::vector<int>* inliers, PnpRansacResult* result) {
  if (result == nullptr || inliers == nullptr) return {Errc::kInvalid, "solvePnpRansac: null output"};
  *result = PnpRansacResult{};
  if (Status s = config.validate(); !s) return s;
  if (!(focal_px > 0.0)) return {Errc::kInvalid, "solvePnpRansac: focal_px must be > 0"};
  if (p_w.size() != xy.size())
    return {Errc::kInvalid, "solvePnpRansac: " + std::to_string(p_w.size()) + " points and " +
                                std::to_string(xy.size()) + " plane points"};
  cv::Vec3d rvec, tvec;
  inliers->clear();
  const int flags = config.solver == PnpSolver::kAp3p ? cv::SOLVEPNP_AP3P : cv::SOLVEPNP_P3P;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(pointsMat(p_w), planeMat(xy), cv::Matx33d::eye(), cv::noArray(), rvec, tvec, false,
                            config.iterations, static_cast<float>(config.threshold_px / focal_px), config.confidence,
                            *inliers, flags);
  } catch (const cv::Exception&) {
    ok = false;  // degenerate sample sets make OpenCV throw: a failed verification, not an error
  }
  result->inliers = ok ? static_cast<int>(inliers->size()) : 0;
  if (result->inliers == 0) return Status::ok();
  Eigen::Matrix3d R_c_w;
  result->pose_valid = rotationFromRodrigues(rvec, &R_c_w);
  if (result->pose_valid)
    result->T_c_w = SE3(Eigen::Quaterniond(R_c_w).normalized(), Eigen::Vector3d(tvec[0], tvec[1], tvec[2]));
  return Status::ok();
}

bool refinePnpLm(std::span<const Eigen::Vector3d> p_w, std::span<const Eigen::Vector2d> xy, SE3* T_c_w) {
  const Eigen::Matrix3d R0 = T_c_w->rotationMatrix();
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = R0(r, c);
  cv::Vec3d rvec;
  cv::Rodrigues(R, rvec);
  const Eigen::Vector3d t0 = T_c_w->translation();
  cv::Vec3d tvec(t0.x(), t0.y(), t0.z());
  try {
    cv::solvePnPRefineLM(pointsMat(p_w), planeMat(xy), cv::Matx33d::eye(), cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
    return false;
  }
  Eigen::Matrix3d R_c_w;
  const bool r_ok = rotationFromRodrigues(rvec, &R_c_w);
  const Eigen::Vector3d t(tvec[0], tvec[1], tvec[2]);
  if (!r_ok || !t.allFinite()) return false;
  *T_c_w = SE3(Eigen::Quaterniond(R_c_w).normalized(), t);
  return true;
}

}  // namespace flyvo::reloc
