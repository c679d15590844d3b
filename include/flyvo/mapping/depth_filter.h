#pragma once
// The depth filter of SVO's mapping back end: the seed store. One seed per new keyframe
// corner (seed.h: its state and maths), updated by every later frame through a direct
// epipolar search (epipolar_search.h).
//
// Data flow: addKeyframe() starts seeds, update() refines them with a new frame and its pose,
// converged seeds leave as 3-D points through a caller-provided buffer, outliers are removed
// and counted. The store is sized once, by create(); addKeyframe() and update() allocate
// nothing. The filter knows nothing of the front end's map: it takes images as views, poses
// as SE3 and pixels as arrays, so either thread layout can call it.
//
// Pose convention: T_w_c maps camera points into the world.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/frame_id.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/mapping/depth_filter_config.h"
#include "flyvo/mapping/epipolar_search.h"
#include "flyvo/mapping/seed.h"

namespace flyvo::mapping {

// A converged seed, handed out as a map point candidate.
struct ConvergedPoint {
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();  // world point, m
  FrameId ref_keyframe_id;
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();  // where the reference keyframe saw it
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();
  int level = 0;
  double depth_ref = 0.0;  // along the bearing, m
  double sigma_inv_depth = 0.0;
  std::uint64_t seed_id = 0;
};

// Monotonic counters since construction.
struct DepthFilterStats {
  std::uint64_t seeds_added = 0;
  std::uint64_t dropped_full = 0;      // oldest seeds dropped to make room (full policy)
  std::uint64_t rejected_pixels = 0;   // pixels too close to the border or not unprojectable
  std::uint64_t converged = 0;         // handed out
  std::uint64_t handout_deferred = 0;  // converged but the output buffer was full; kept
  std::uint64_t removed_outlier = 0;   // inlier ratio fell below min_inlier_ratio
  std::uint64_t removed_diverged = 0;  // non-finite or non-positive inverse depth
  std::uint64_t removed_keyframe = 0;  // their keyframe was removed by the caller
  std::uint64_t measurements = 0;      // successful epipolar matches
  std::uint64_t search_failures = 0;   // searched, no match (counts as outlier evidence)
  std::uint64_t skipped_low_baseline = 0;
  std::uint64_t skipped_not_visible = 0;  // out of view, segment too long, or warp failed
  std::uint64_t templates_reused = 0;     // searches that reused the seed's last template
};

// What one update() call did.
struct UpdateSummary {
  int converged_written = 0;  // entries of the output buffer filled
  int measured = 0;
  int failed = 0;
  int removed = 0;  // outliers and diverged seeds (converged ones are not counted)
};

class DepthFilter {
 public:
  // Checks the configuration and the camera, then allocates every buffer.
  static Result<DepthFilter> create(const DepthFilterConfig& config, const CameraModel& camera);
  // Bytes the seed store of `config` allocates (create()).
  static std::size_t bytes(const DepthFilterConfig& config);

  DepthFilter(DepthFilter&&) = default;
  DepthFilter& operator=(DepthFilter&&) = default;
  DepthFilter(const DepthFilter&) = delete;
  DepthFilter& operator=(const DepthFilter&) = delete;

  // Starts seeds at `pixels` of keyframe `keyframe_id` (pose T_w_kf). depth_mean and
  // depth_min (m) describe the scene the keyframe sees. When the store is full, the oldest
  // seeds are dropped (stats().dropped_full); if `pixels` alone exceeds the capacity, only
  // the first `capacity` are used and the rest count as dropped. Returns the number added;
  // kInvalid for a bad pyramid or depths.
  Result<int> addKeyframe(FrameId keyframe_id, const SE3& T_w_kf, std::span<const ImageView8> pyramid,
                          std::span<const SeedPixel> pixels, double depth_mean, double depth_min);

  // Updates every seed with a new frame. Converged seeds are written to `converged` (as many
  // as fit; the rest stay in the store for the next call) and removed from the store.
  // kInvalid for an empty pyramid.
  Result<UpdateSummary> update(std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                               std::span<ConvergedPoint> converged);

  // Drops every seed of a keyframe (the map removed it). Returns how many.
  int removeKeyframe(FrameId keyframe_id);
  // Drops every seed whose keyframe is not in `keyframe_ids` (the keyframes the map still
  // holds): a converged seed of a dropped keyframe has nowhere to go, so updating it is wasted
  // work, and without this such seeds pile up to the capacity. Counted in
  // stats().removed_keyframe; returns how many. No allocation.
  int retainKeyframes(std::span<const FrameId> keyframe_ids);

  // The front end refined a keyframe's pose: its seeds search from the new one. Returns how
  // many seeds were moved. No allocation.
  int setKeyframePose(FrameId keyframe_id, const SE3& T_w_kf);

  int size() const { return static_cast<int>(order_.size()); }
  int capacity() const { return config_.capacity; }
  const DepthFilterConfig& config() const { return config_; }
  const DepthFilterStats& stats() const { return stats_; }
  // The search update() measures with (for tests and tools that search single seeds).
  const EpipolarSearch& search() const { return search_; }
  // The i-th live seed, oldest first (0 <= i < size()).
  const Seed& seed(int i) const { return slots_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])]; }

 private:
  DepthFilter(const DepthFilterConfig& config, const CameraModel& camera);

  bool isConverged(const SeedState& s) const;
  void dropOldest(int count);
  // Frees the live seeds `drop` picks (counted as removed with their keyframe).
  template <typename Pred>
  int removeSeedsIf(Pred&& drop);

  DepthFilterConfig config_;
  CameraModel camera_;
  EpipolarSearch search_;
  double px_error_angle_ = 0.0;
  std::vector<Seed> slots_;                // capacity entries, never resized after create()
  std::vector<SearchTemplate> templates_;  // one per slot
  std::vector<std::int32_t> order_;        // live slots, oldest first; capacity reserved
  std::vector<std::int32_t> free_;         // free slots (stack); capacity reserved
  std::uint64_t next_seed_id_ = 0;
  DepthFilterStats stats_;
};

}  // namespace flyvo::mapping
