#pragma once
// Verification of one relocalisation candidate: descriptor matches with its map points,
// PnP-RANSAC, Levenberg-Marquardt refinement on the inliers, guided matching and the
// photometric refinement, then the strict acceptance tests (inliers, inlier ratio,
// reprojection RMS). False relocalisation is worse than none, so the final tests are strict;
// only the first, putative stage (min_matches, min_ransac_inliers) is loose, because one
// keyframe of the VO's map holds a few hundred points and a kidnapped view shares a part of
// them. Buffers are sized by the constructor; OpenCV's RANSAC allocates inside.

#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/relocaliser.h"
#include "guided_matcher.h"
#include "keyframe_store.h"
#include "query_frame.h"

namespace flyvo::reloc {

// How far a candidate's verification got; the highest stage over all candidates gives the
// failure reason, since it says most about what went wrong.
enum Stage : int {
  kStageMatches = 1,
  kStageRansac,
  kStageRatio,
  kStageRefine,
  kStageRefinedInliers,
  kStageRms,
  kStageOk,
};

// Static string for the reason a query stopped at `stage` (0: no candidate verified).
const char* stageReason(int stage);

class Verifier {
 public:
  // Borrows config, camera, store and matcher for its lifetime.
  Verifier(const RelocaliserConfig& config, const CameraModel& camera, const KeyframeStore& store,
           GuidedMatcher& matcher);

  // Verifies the keyframe in `slot` against `query` (its image `img`); fills `out` (success or
  // the reason it failed) and returns the stage it reached (higher = got further).
  int verify(int slot, double bow_score, const QueryFrame& query, const ImageView8& img, RelocResult* out);
  // The final inliers of the last verify(): query pixel and world point.
  std::span<const Eigen::Vector2d> inlierPixels() const { return {attempt_uv_.data(), n_attempt()}; }
  std::span<const Eigen::Vector3d> inlierPoints() const { return {attempt_pw_.data(), n_attempt()}; }

 private:
  std::size_t n_attempt() const { return static_cast<std::size_t>(attempt_n_); }
  // The candidate's descriptor matches into pnp_; returns their count.
  int putativeMatches(int slot, const QueryFrame& query);
  // PnP-RANSAC and the first refinement on its inliers, into *T_c_w; returns the stage
  // reached (kStageRefine and beyond: the pose is set).
  int ransac(int m, RelocResult* out, SE3* T_c_w);
  // Guided matching and two rounds of refinement on its matches; updates m, returns 0 or the
  // stage it failed at.
  int guidedRefine(int slot, const QueryFrame& query, SE3* T_c_w, int* m, RelocResult* out);
  // Final inliers and RMS against T_c_w, and the acceptance tests.
  int accept(int m, int putative, const SE3& T_c_w, RelocResult* out);
  // Levenberg-Marquardt on the first n refine_ pairs, from and into T_c_w. False on failure.
  bool refinePose(int n, SE3* T_c_w);
  // Gauss-Newton on the same pairs' pixel errors (refine_.uv) through the lens model, from and
  // into T_c_w; a step that raises the error is not taken.
  void refineInPixels(int n, SE3* T_c_w) const;
  // Copies the pnp_ pairs that reproject within thr_px under T_c_w into refine_; returns how many.
  int selectWithin(int m, const SE3& T_c_w, double thr_px);

  const RelocaliserConfig& config_;
  const CameraModel& camera_;
  const KeyframeStore& store_;
  GuidedMatcher& matcher_;
  std::vector<std::pair<int, int>> matches_;
  Correspondences pnp_;  // the putative pairs
  std::vector<int> pnp_inliers_;
  Correspondences refine_;  // the pairs a refinement runs on
  std::vector<Eigen::Vector2d> attempt_uv_;
  std::vector<Eigen::Vector3d> attempt_pw_;
  int attempt_n_ = 0;
};

}  // namespace flyvo::reloc
