#pragma once
// Loop detection and Sim(3) verification: on every new keyframe, is this a place seen long
// ago, and by what similarity does the odometry's world have to move to agree with it?
//
//   addKeyframe  ORB at the keyframe's map-point pixels (flyvo's own extractor) plus extra
//                corners up to descriptors_per_keyframe -> BoW vector -> the keyframe
//                database is queried, leaving out the newest exclude_recent_keyframes
//                keyframes and those of the last exclude_recent_s seconds -> candidates
//                grouped into islands -> an island must be consistent with the islands found
//                by the previous keyframes (ORB-SLAM's consistency groups) min_consistent
//                times in a row before any geometry is tried -> Sim(3) verification against
//                the island's best keyframe and its neighbours.
//   verification descriptor matches (ratio test) between the keyframe's map points and the
//                candidate's -> 3-D-3-D RANSAC over minimal samples of three point pairs,
//                Eigen::umeyama with scaling (Horn/Umeyama's closed form; opengv's
//                threept_arun has no scale and its sac problems would allocate per call)
//                -> inliers by reprojection in both keyframes -> guided matching: the map
//                points of the candidate's neighbours moved by the Sim(3) and projected into
//                the keyframe, matched by descriptor within guided_radius_px -> Umeyama
//                refit on all inliers -> acceptance: inliers, inlier ratio, reprojection RMS
//                and the Sim(3)'s covariance (from the Jacobian of the 3-D residuals) whose
//                translation and rotation standard deviations must stay small.
//   gating       with a position prior (the pose graph's estimate of the keyframe and its
//                uncertainty), candidates whose stored position lies outside the gate are
//                left out; without one (lost, or the graph is uncertain) the search is
//                global.
//
// Fixed memory: create() sizes every buffer (keyframe slots, descriptors, points, the BoW
// database, match and RANSAC scratch); addKeyframe() allocates nothing. When all slots are
// taken the oldest keyframe is evicted (the database's own policy).
//
// One owner: not thread-safe. Meant for the loop thread.

#include <cstdint>
#include <memory>
#include <span>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/sim3.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::loop {

struct LoopDetectorConfig {
  int max_keyframes = 2000;            // keyframe slots (oldest evicted when full)
  int max_points_per_keyframe = 300;   // map points described per keyframe
  int descriptors_per_keyframe = 500;  // map points + extra ORB corners, for the BoW vector
  int min_keyframe_points = 30;        // fewer described map points: not indexed
  // Keyframes not searched: the newest this many (the tracker's window and its neighbours) and
  // those younger than exclude_recent_s.
  int exclude_recent_keyframes = 20;
  double exclude_recent_s = 10.0;
  int top_k = 8;                // database candidates per query
  float min_bow_score = 0.02f;  // raw L1 score at least
  // A candidate's score relative to the best score of the newest keyframes' (the reference
  // views of the same place, DBoW2's normalisation) must reach this.
  float min_relative_score = 0.5f;
  double island_gap_s = 1.5;  // keyframes within this time of each other form one island
  int min_consistent = 2;     // consecutive keyframes finding the same island before verifying
  int verify_candidates = 2;  // islands verified per keyframe at most

  float ratio_test = 0.8f;
  int max_hamming = 64;
  int min_matches = 20;  // putative matches before RANSAC
  int ransac_iterations = 300;
  double ransac_px = 3.0;       // inlier reprojection error in both keyframes
  int neighbour_keyframes = 4;  // candidate's neighbours (on each side) for guided matching
  double guided_radius_px = 8.0;
  int guided_max_hamming = 60;
  int min_inliers = 40;
  float min_inlier_ratio = 0.4f;
  double max_rms_px = 1.5;
  // The Sim(3)'s standard deviations from its covariance: translation relative to the median
  // depth of the keyframe's points, rotation in degrees.
  double max_translation_sigma = 0.02;
  double max_rotation_sigma_deg = 0.5;
  // A position prior's gate: candidates farther than this many standard deviations away are
  // not verified; the search is global when the prior's standard deviation is above
  // gate_max_sigma_m or no prior is given.
  double gate_sigmas = 3.0;
  double gate_max_sigma_m = 50.0;

  // ORB of the keyframes (the relocaliser's keyframe pyramid).
  int orb_levels = 3;
  float orb_scale_factor = 2.0f;
  int orb_fast_threshold = 20;
  int orb_extra_min_level = 1;

  Status validate() const;
};

// An accepted (or, with accepted false, the best rejected) loop.
struct LoopResult {
  bool accepted = false;
  std::int64_t query_id = -1;  // the new keyframe
  std::int64_t match_id = -1;  // the old one
  std::int64_t query_t_ns = 0;
  std::int64_t match_t_ns = 0;
  // Maps the odometry world at the query into the odometry world at the match:
  // p_match_world = S_match_query * p_query_world.
  Sim3 S_match_query;
  // The loop edge between the keyframes: T_w_match^-1 * S_match_query * T_w_query (query camera
  // into match camera, match's scale), with its covariance and information in Sim3's tangent
  // order [t; w; log s], perturbed on the left (in the match camera's frame).
  Sim3 S_mc_qc;
  Matrix7d covariance = Matrix7d::Zero();
  Matrix7d information = Matrix7d::Zero();
  int matches = 0;
  int inliers = 0;
  double rms_px = 0.0;
  double bow_score = 0.0;
  double translation_sigma = 0.0;  // relative to the median depth
  double rotation_sigma_deg = 0.0;
  // Static string: "ok" or why the last verification failed.
  const char* reason = "not run";
};

struct LoopDetectorStats {
  std::uint64_t keyframes = 0;
  std::uint64_t refused = 0;     // too few points
  std::uint64_t candidates = 0;  // islands that passed the BoW tests
  std::uint64_t consistent = 0;  // islands consistent enough to verify
  std::uint64_t verifications = 0;
  std::uint64_t accepted = 0;
};

// A position prior of the keyframe (world of the odometry) for the gate.
struct PositionPrior {
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();
  double sigma_m = -1.0;  // < 0: none (global search)
};

class LoopDetector {
 public:
  // Borrows `vocabulary` (it must outlive this object). `camera` is the keyframes' model.
  static Result<std::unique_ptr<LoopDetector>> create(const LoopDetectorConfig& config,
                                                      const reloc::Vocabulary& vocabulary, const CameraModel& camera);
  LoopDetector(const LoopDetector&) = delete;
  LoopDetector& operator=(const LoopDetector&) = delete;
  ~LoopDetector();

  const LoopDetectorConfig& config() const;
  const LoopDetectorStats& stats() const;
  int size() const;

  // A keyframe: pixel px[i] observes world point p_w[i] (the odometry's world). Returns the
  // loop it closes, if any (accepted), else the reason. Allocation free.
  LoopResult addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img, const SE3& T_w_c,
                         std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w,
                         const PositionPrior& prior = {});
  // Verifies keyframe `query_id` against `match_id`, both already added, without the BoW
  // and consistency stages (a known pair; tests). Allocation free.
  LoopResult verifyPair(std::int64_t query_id, std::int64_t match_id);
  void clear();  // a new world: no old keyframe can close a loop

 private:
  struct Impl;
  explicit LoopDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace flyvo::loop
