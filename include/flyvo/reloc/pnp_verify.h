#pragma once
// Geometric verification of a relocalisation candidate: match the lost frame's ORB
// descriptors against a candidate keyframe's map points (Hamming distance, Lowe ratio test,
// one-to-one), then PnP-RANSAC (cv::solvePnPRansac with AP3P/P3P minimal solvers) for the
// camera pose in the map's world frame.
//
// Runs on the relocaliser thread, not the tracker's: OpenCV's RANSAC allocates internally.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

enum class PnpSolver { kAp3p, kP3p };

struct PnpVerifyConfig {
  int max_hamming = 64;          // a match needs distance <= this (bits of 256)
  float ratio = 0.8f;            // best < ratio * second best (Lowe)
  int min_matches = 20;          // fewer putative matches: fail before RANSAC
  int min_inliers = 15;          // fewer RANSAC inliers: fail
  double reprojection_px = 3.0;  // RANSAC inlier threshold (level-0 pixels)
  int ransac_iterations = 300;
  double confidence = 0.999;
  PnpSolver solver = PnpSolver::kAp3p;

  Status validate() const;
};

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

struct PnpVerifyResult {
  bool success = false;
  SE3 T_w_c;              // camera to world, valid when success
  int matches = 0;        // putative descriptor matches
  int inliers = 0;        // RANSAC inliers
};

// Bad input (size mismatch, invalid camera or config) returns an error; a candidate that does
// not verify is not an error: result->success is false and the counts say how far it got.
Status verifyPnp(const PnpQuery& query, const PnpCandidate& candidate, const CameraModel& camera,
                 const PnpVerifyConfig& config, PnpVerifyResult* result);

// The putative matches used by verifyPnp: pairs (query index, candidate index). Exposed for
// tests and for the relocaliser's own diagnostics; returns the number written to `out`.
int matchDescriptors(const PnpQuery& query, const PnpCandidate& candidate, int max_hamming,
                     float ratio, std::span<std::pair<int, int>> out);

}  // namespace flyvo::reloc
