#pragma once
// The relocaliser's geometry against one candidate keyframe, and flyvo's one wrapper of
// OpenCV's PnP: match the lost frame's ORB descriptors against the candidate's map points
// (Hamming distance, Lowe ratio test, one-to-one), PnP-RANSAC (cv::solvePnPRansac with the
// AP3P or P3P minimal solver) for the camera pose, and Levenberg-Marquardt refinement of a
// pose on its inliers. Poses are solved on the z = 1 plane with an identity K, so any
// distortion model works: the caller unprojects its pixels, and pixel thresholds scale by
// the focal length.
//
// Runs on the mapper thread, not the tracker's: OpenCV allocates inside RANSAC.

#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

enum class PnpSolver { kAp3p, kP3p };

// The lost frame: descriptors and their pixels (distorted, as detected).
struct PnpQuery {
  std::span<const OrbDescriptor> descriptors;
  std::span<const Eigen::Vector2d> uv;
  const FeatureVector* direct_index = nullptr;  // optional; with the candidate's, restricts matching
};

// A candidate keyframe's map points: descriptors and world positions.
struct PnpCandidate {
  std::span<const OrbDescriptor> descriptors;
  std::span<const Eigen::Vector3d> p_w;
  const FeatureVector* direct_index = nullptr;
};

// The putative matches: pairs (query index, candidate index), one per candidate point;
// returns the number written to `out`.
int matchDescriptors(const PnpQuery& query, const PnpCandidate& candidate, int max_hamming, float ratio,
                     std::span<std::pair<int, int>> out);

struct PnpRansacConfig {
  double threshold_px = 2.0;  // inlier threshold, level-0 pixels
  int iterations = 500;
  double confidence = 0.999;
  PnpSolver solver = PnpSolver::kAp3p;

  Status validate() const;
};

struct PnpRansacResult {
  int inliers = 0;          // RANSAC inliers, 0 when RANSAC failed
  bool pose_valid = false;  // T_c_w is finite (only set when inliers > 0)
  SE3 T_c_w;                // world to camera
};

// PnP-RANSAC on pairs (p_w[i], xy[i]), xy on the z = 1 plane; `focal_px` turns threshold_px
// into plane units. `inliers` receives the inliers' indices (reserve it to keep the call
// from growing it). Bad input (sizes differ, invalid config) is an error; a set that does not
// verify is not: result->inliers says how far it got.
Status solvePnpRansac(std::span<const Eigen::Vector3d> p_w, std::span<const Eigen::Vector2d> xy, double focal_px,
                      const PnpRansacConfig& config, std::vector<int>* inliers, PnpRansacResult* result);

// Levenberg-Marquardt refinement of T_c_w on the pairs (cv::solvePnPRefineLM on the
// z = 1 plane). False, T_c_w untouched, when OpenCV fails or the result is not finite.
bool refinePnpLm(std::span<const Eigen::Vector3d> p_w, std::span<const Eigen::Vector2d> xy, SE3* T_c_w);

}  // namespace flyvo::reloc
