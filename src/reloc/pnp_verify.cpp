#include "flyvo/reloc/pnp_verify.h"

#include <algorithm>
#include <limits>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace flyvo::reloc {
namespace {

struct Best2 {
  int best = std::numeric_limits<int>::max();
  int second = std::numeric_limits<int>::max();
  int index = -1;
  void offer(int d, int i) {
    if (d < best) {
      second = best;
      best = d;
      index = i;
    } else if (d < second) {
      second = d;
    }
  }
};

}  // namespace

Status PnpVerifyConfig::validate() const {
  if (max_hamming < 0 || max_hamming > 256) return {Errc::kInvalid, "pnp max_hamming must be 0..256"};
  if (!(ratio > 0.0f) || ratio > 1.0f) return {Errc::kInvalid, "pnp ratio must be in (0, 1]"};
  if (min_matches < 4) return {Errc::kInvalid, "pnp min_matches must be >= 4 (P3P needs 3 + 1 to disambiguate)"};
  if (min_inliers < 4) return {Errc::kInvalid, "pnp min_inliers must be >= 4"};
  if (!(reprojection_px > 0.0)) return {Errc::kInvalid, "pnp reprojection_px must be > 0"};
  if (ransac_iterations < 1) return {Errc::kInvalid, "pnp ransac_iterations must be >= 1"};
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
                                     candidate.descriptors[static_cast<std::size_t>(ci)]), ci);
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
                                 candidate.descriptors[static_cast<std::size_t>(ci)]), ci);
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

Status verifyPnp(const PnpQuery& query, const PnpCandidate& candidate, const CameraModel& camera,
                 const PnpVerifyConfig& config, PnpVerifyResult* result) {
  if (result == nullptr) return {Errc::kInvalid, "verifyPnp: result is null"};
  *result = PnpVerifyResult{};
  if (Status s = config.validate(); !s) return s;
  if (Status s = camera.validate(); !s) return s;
  if (query.descriptors.size() != query.uv.size())
    return {Errc::kInvalid, "verifyPnp: query has " + std::to_string(query.descriptors.size()) + " descriptors and " +
                                std::to_string(query.uv.size()) + " pixels"};
  if (candidate.descriptors.size() != candidate.p_w.size())
    return {Errc::kInvalid, "verifyPnp: candidate has " + std::to_string(candidate.descriptors.size()) +
                                " descriptors and " + std::to_string(candidate.p_w.size()) + " points"};

  std::vector<std::pair<int, int>> matches(query.descriptors.size());
  const int n = matchDescriptors(query, candidate, config.max_hamming, config.ratio, matches);
  result->matches = n;
  if (n < config.min_matches) return Status::ok();

  // Normalised image coordinates (distortion removed through the camera model), so one
  // identity K serves every distortion model; the pixel threshold scales by the focal length.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  object.reserve(static_cast<std::size_t>(n));
  image.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const auto [qi, ci] = matches[static_cast<std::size_t>(i)];
    Eigen::Vector3d f;
    if (!camera.unproject(query.uv[static_cast<std::size_t>(qi)], &f) || f.z() <= 1e-9) continue;
    const Eigen::Vector3d& p = candidate.p_w[static_cast<std::size_t>(ci)];
    object.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(f.x() / f.z(), f.y() / f.z());
  }
  if (static_cast<int>(object.size()) < config.min_matches) return Status::ok();

  const cv::Matx33d K = cv::Matx33d::eye();
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const double focal = 0.5 * (camera.fx + camera.fy);
  const int flags = config.solver == PnpSolver::kAp3p ? cv::SOLVEPNP_AP3P : cv::SOLVEPNP_P3P;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, config.ransac_iterations,
                            static_cast<float>(config.reprojection_px / focal), config.confidence, inliers, flags);
  } catch (const cv::Exception&) {
    // Degenerate input (e.g. all points coincide) makes OpenCV throw; that is a failed
    // verification, not an API error.
    ok = false;
  }
  result->inliers = static_cast<int>(inliers.size());
  if (!ok || result->inliers < config.min_inliers) return Status::ok();

  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d R_c_w;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R_c_w(r, c) = R(r, c);
  const Eigen::Vector3d t_c_w(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  result->T_w_c = SE3(R_c_w, t_c_w).inverse();
  result->success = true;
  return Status::ok();
}

}  // namespace flyvo::reloc
