#pragma once
// The depth filter of SVO's mapping back end: one seed per new keyframe corner, an
// inverse-depth Gaussian x Beta inlier/outlier model (Vogiatzis & Hernandez, "Video-based,
// real-time multi-view stereo", IVC 2011), updated by every later frame through a direct
// epipolar search (ZMSSD on an affine-warped 8x8 patch, then a 1-D sub-pixel refinement).
//
// Data flow: addKeyframe() starts seeds, update() refines them with a new frame and its pose,
// converged seeds leave as 3-D points through a caller-provided buffer, outliers are removed
// and counted. The store is sized once, by create(); addKeyframe() and update() allocate
// nothing. The filter knows nothing of the front end's map: it takes images as views, poses
// as SE3 and pixels as arrays, so either thread layout can call it.
//
// Pose convention: T_w_c maps camera points into the world; T_cur_ref maps reference-camera
// points into the current camera.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/vision/camera_f.h"

namespace flyvo::mapping {

// The filter state of one seed. Inverse depth rho ~ N(mu, sigma2) with inlier ratio
// pi ~ Beta(a, b); z_range is the width (in inverse depth, 1/m) of the uniform outlier
// density.
struct SeedState {
  double mu = 0.0;       // mean inverse depth, 1/m
  double sigma2 = 0.0;   // variance of the inverse depth, 1/m^2
  double a = 10.0;       // Beta: inlier evidence
  double b = 10.0;       // Beta: outlier evidence
  double z_range = 0.0;  // outlier density support, 1/m

  double inlierRatio() const { return a / (a + b); }
};

// A seed: its filter state and what is needed to search for it in later frames.
struct Seed {
  static constexpr int kRefPatchSize = 24;  // raw pixels kept around the corner, ref level

  SeedState state;
  std::uint64_t id = 0;             // unique, increasing in creation order
  std::int64_t ref_keyframe_id = 0;
  SE3 T_w_ref;                      // reference keyframe pose at seed creation
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();  // unit bearing, reference camera
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();  // level-0 pixel in the reference image
  int level = 0;                    // pyramid level the corner was found at
  int n_updates = 0;                // successful measurements
  // A block of the reference keyframe's level-`level` image around the corner, copied
  // unchanged so the keyframe image need not outlive the seed. patch_center is the corner
  // position in this block's pixel coordinates.
  std::array<std::uint8_t, kRefPatchSize * kRefPatchSize> ref_patch{};
  Eigen::Vector2f patch_center = Eigen::Vector2f::Zero();
  // The reference rays 4 ref-level pixels right of and below the corner, on the z = 1 plane:
  // the affine warp of every search projects them, and unprojecting them once here keeps a
  // distorted camera's iterative unprojection out of the per-frame work.
  Eigen::Vector3d n_right = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d n_down = Eigen::Vector3d::UnitZ();

  ImageView8 refPatchView() const { return {ref_patch.data(), kRefPatchSize, kRefPatchSize, kRefPatchSize}; }
};

// The affinely warped 8x8 template of a seed's last search and what the search derives from
// it. At 70 Hz the warp of consecutive frames differs by a few thousandths, so the next search
// reuses it while the warp stays within DepthFilterConfig::template_reuse_tolerance.
struct SearchTemplate {
  static constexpr int kArea = 64;
  int level = -1;  // search level it was warped for; -1: empty
  Eigen::Matrix2f A_ref_cur = Eigen::Matrix2f::Zero();  // the warp it was made with
  std::array<float, kArea> tmpl{};  // row-major
  std::array<float, kArea> gx{};    // central differences of the warped patch
  std::array<float, kArea> gy{};
  std::array<std::uint8_t, kArea> tmpl8{};  // rounded, for the integer ZMSSD scan
  std::int32_t sum_ref = 0;
  std::int32_t sumsq_ref = 0;
  // Sums of tmpl, tmpl * gx and tmpl * gy: the template's share of the sub-pixel moments.
  double sum_tmpl = 0.0;
  double sum_tmpl_gx = 0.0;
  double sum_tmpl_gy = 0.0;
};

struct DepthFilterConfig {
  int capacity = 2000;                // seeds held at most
  int max_search_level = 3;           // coarsest pyramid level the epipolar search may use
  double pixel_noise = 1.0;           // measurement error along the epipolar line, pixels
  // Converged once sqrt(sigma2) < z_range / convergence_ratio (SVO's seed_convergence_sigma2_thresh).
  double convergence_ratio = 200.0;
  // ... and only with a / (a + b) above this (Vogiatzis & Hernandez's eta_inlier). The
  // search window mu +- 2 sigma makes false matches look like inliers to the mixture once
  // sigma is small, so the variance alone cannot tell a consistent seed from a lucky one;
  // the failed searches in between keep the inlier ratio of a bad seed low.
  double min_converged_inlier_ratio = 0.6;
  double min_inlier_ratio = 0.2;      // a / (a + b) below this: outlier, removed
  double zmssd_threshold_per_pixel = 2000.0;  // best ZMSSD / 64 above this: no match
  double epipolar_step_px = 0.7;      // search step along the line, search-level pixels
  double max_epipolar_length_px = 1000.0;  // longer segments (level 0) are not searched
  // No update (and no penalty) while the baseline is below this fraction of the seed's depth:
  // a hovering camera must not turn every seed into an outlier.
  double min_baseline_ratio = 0.002;
  int subpixel_iterations = 10;
  double subpixel_convergence_px = 0.03;
  // Largest change of any entry of the template warp (search-level offsets to ref-level
  // offsets) that still reuses the last search's template; it moves a sample at most
  // 9 x this many ref-level pixels. 0 warps a fresh template every search.
  double template_reuse_tolerance = 0.01;

  Status validate() const;
};

// A pixel to start a seed from, as found by the front end's corner detector.
struct SeedPixel {
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // level 0
  int level = 0;
};

// A converged seed, handed out as a map point candidate.
struct ConvergedPoint {
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();  // world point, m
  std::int64_t ref_keyframe_id = 0;
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();  // where the reference keyframe saw it
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();
  int level = 0;
  double depth_ref = 0.0;    // along the bearing, m
  double sigma_inv_depth = 0.0;
  std::uint64_t seed_id = 0;
};

// Monotonic counters since construction.
struct DepthFilterStats {
  std::uint64_t seeds_added = 0;
  std::uint64_t dropped_full = 0;       // oldest seeds dropped to make room (full policy)
  std::uint64_t rejected_pixels = 0;    // pixels too close to the border or not unprojectable
  std::uint64_t converged = 0;          // handed out
  std::uint64_t handout_deferred = 0;   // converged but the output buffer was full; kept
  std::uint64_t removed_outlier = 0;    // inlier ratio fell below min_inlier_ratio
  std::uint64_t removed_diverged = 0;   // non-finite or non-positive inverse depth
  std::uint64_t removed_keyframe = 0;   // their keyframe was removed by the caller
  std::uint64_t measurements = 0;       // successful epipolar matches
  std::uint64_t search_failures = 0;    // searched, no match (counts as outlier evidence)
  std::uint64_t skipped_low_baseline = 0;
  std::uint64_t skipped_not_visible = 0;  // out of view, segment too long, or warp failed
  std::uint64_t templates_reused = 0;     // searches that reused the seed's last template
};

// What one update() call did.
struct UpdateSummary {
  int converged_written = 0;  // entries of the output buffer filled
  int measured = 0;
  int failed = 0;
  int removed = 0;            // outliers and diverged seeds (converged ones are not counted)
};

// Outcome of one epipolar search.
enum class SearchResult {
  kFound,
  kNotVisible,     // the depth interval does not project into the current image
  kLowBaseline,
  kTooLong,        // the epipolar segment exceeds max_epipolar_length_px
  kWarpFailed,     // affine warp not computable or leaves the stored reference patch
  kNoMatch,        // best ZMSSD above threshold
  kRefineFailed,   // sub-pixel refinement left the image or did not converge
  kTriangulationFailed,
};

const char* searchResultName(SearchResult r);

struct EpipolarMatch {
  Eigen::Vector2d px_cur = Eigen::Vector2d::Zero();  // level 0, sub-pixel
  int search_level = 0;
  double depth = 0.0;   // along the reference bearing (depth = |p_ref|), m
  double zmssd = 0.0;   // best integer-position score
  bool template_reused = false;  // the search matched with the seed's previous template
};

class DepthFilter {
 public:
  // Checks the configuration and the camera, then allocates every buffer.
  static Result<DepthFilter> create(const DepthFilterConfig& config, const CameraModel& camera);

  DepthFilter(DepthFilter&&) = default;
  DepthFilter& operator=(DepthFilter&&) = default;
  DepthFilter(const DepthFilter&) = delete;
  DepthFilter& operator=(const DepthFilter&) = delete;

  // The Vogiatzis-Hernandez update of one seed with an inverse-depth measurement x (1/m)
  // of variance tau2 (1/m^2): the posterior of a Gaussian x Beta prior under the mixture
  // likelihood pi N(x | rho, tau2) + (1 - pi) U(x), projected back onto Gaussian x Beta by
  // moment matching. Pure. Returns `s` unchanged if tau2 or the state is not usable
  // (non-positive or non-finite variances, zero evidence).
  [[nodiscard]] static SeedState updateSeed(const SeedState& s, double x, double tau2);

  // Depth uncertainty (m) of a point at depth z (m) along the reference bearing f_ref, from an
  // angular error of px_error_angle (rad) on the current ray: the depth change that moves the
  // current ray by that angle (SVO's computeTau). T_ref_cur maps current-camera points into
  // the reference camera.
  [[nodiscard]] static double computeTau(const SE3& T_ref_cur, const Eigen::Vector3d& f_ref, double z,
                                         double px_error_angle);

  // Variance in inverse depth (1/m^2) equivalent to depth +- tau around z.
  [[nodiscard]] static double inverseDepthVariance(double z, double tau);

  // The angle one pixel of noise subtends for this camera (rad).
  [[nodiscard]] static double pixelErrorAngle(const CameraModel& camera, double pixel_noise);

  // Initial state for a new seed (SVO): mu = 1 / depth_mean, z_range = 1 / depth_min,
  // sigma2 = z_range^2 / 36, a = b = 10.
  [[nodiscard]] static SeedState initialState(double depth_mean, double depth_min);

  // Builds a seed for a corner of a keyframe. `pyramid` holds the keyframe's levels (level i
  // half the size of level i-1, as vision::ImagePyramid makes them). Fails when the corner is
  // too close to the border for the reference patch or cannot be unprojected.
  [[nodiscard]] bool makeSeed(std::int64_t keyframe_id, const SE3& T_w_ref,
                              std::span<const ImageView8> pyramid, const SeedPixel& pixel,
                              double depth_mean, double depth_min, Seed* seed) const;

  // Searches the seed's inverse-depth interval mu +- 2 sigma along its epipolar segment in the
  // current frame. Does not modify the seed. `reuse` is the seed's template from its last
  // search: used when the warp is within template_reuse_tolerance of the one it was made with,
  // rebuilt otherwise. Without it the template is built for this search only.
  [[nodiscard]] SearchResult findEpipolarMatch(const Seed& seed, std::span<const ImageView8> pyramid,
                                               const SE3& T_w_cur, EpipolarMatch* match,
                                               SearchTemplate* reuse = nullptr) const;

  // Starts seeds at `pixels` of keyframe `keyframe_id` (pose T_w_kf). depth_mean and
  // depth_min (m) describe the scene the keyframe sees. When the store is full, the oldest
  // seeds are dropped (stats().dropped_full); if `pixels` alone exceeds the capacity, only
  // the first `capacity` are used and the rest count as dropped. Returns the number added;
  // kInvalid for a bad pyramid or depths.
  Result<int> addKeyframe(std::int64_t keyframe_id, const SE3& T_w_kf, std::span<const ImageView8> pyramid,
                          std::span<const SeedPixel> pixels, double depth_mean, double depth_min);

  // Updates every seed with a new frame. Converged seeds are written to `converged` (as many
  // as fit; the rest stay in the store for the next call) and removed from the store.
  // kInvalid for an empty pyramid.
  Result<UpdateSummary> update(std::span<const ImageView8> pyramid, const SE3& T_w_cur,
                               std::span<ConvergedPoint> converged);

  // Drops every seed of a keyframe (the map removed it). Returns how many.
  int removeKeyframe(std::int64_t keyframe_id);
  // Drops every seed whose keyframe is not in `keyframe_ids` (the keyframes the map still
  // holds): a converged seed of a dropped keyframe has nowhere to go, so updating it is wasted
  // work, and without this such seeds pile up to the capacity. Counted in
  // stats().removed_keyframe; returns how many. No allocation.
  int retainKeyframes(std::span<const std::int64_t> keyframe_ids);

  // The front end refined a keyframe's pose: its seeds search from the new one. Returns how
  // many seeds were moved. No allocation.
  int setKeyframePose(std::int64_t keyframe_id, const SE3& T_w_kf);

  int size() const { return static_cast<int>(order_.size()); }
  int capacity() const { return config_.capacity; }
  const DepthFilterConfig& config() const { return config_; }
  const DepthFilterStats& stats() const { return stats_; }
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
  // The same camera in float, for the projections of every search (the segment ends, the
  // warp's three points): level-0 pixels to ~1e-4 px, far below the search step.
  vision::CameraF camera_f_;
  double px_error_angle_ = 0.0;
  std::vector<Seed> slots_;             // capacity entries, never resized after create()
  std::vector<SearchTemplate> templates_;  // one per slot
  std::vector<std::int32_t> order_;     // live slots, oldest first; capacity reserved
  std::vector<std::int32_t> free_;      // free slots (stack); capacity reserved
  std::uint64_t next_seed_id_ = 0;
  DepthFilterStats stats_;
};

}  // namespace flyvo::mapping
