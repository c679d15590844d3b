#pragma once
// The relocaliser: recovers a lost camera's pose in the existing map, in the map's own world
// frame and scale (keyframes in, queries in, results out).
//
//   addKeyframe   ORB at the keyframe's map-point pixels (the 3-D-known ones) plus extra ORB
//                 corners up to descriptors_per_keyframe; the BoW vector of all of them goes
//                 into the keyframe database, the map points' descriptors and world points
//                 into a fixed slot of this object.
//   relocalise    ORB corners of the lost frame -> BoW -> top_k keyframes -> for each,
//                 Hamming matching with the ratio test against its map points (within
//                 level-1 vocabulary nodes by default) -> PnP-RANSAC
//                 (AP3P or P3P) -> Levenberg-Marquardt refinement of the pose on the inliers
//                 -> guided matching (ORB-SLAM's search by projection): the map points of the
//                 guided_keyframes keyframes nearest to that pose are projected into the
//                 query and matched by descriptor within guided_radius_px -> refinement on
//                 those -> (refine_matches) each inlier re-found by aligning the keyframe's
//                 patch of its point in the query, the pose refitted -> strict acceptance tests (inliers, inlier ratio,
//                 reprojection RMS). The candidate with the most accepted inliers wins. False relocalisation is worse
//                 than none, so the final tests are strict; only the first, putative stage (min_matches,
//                 min_ransac_inliers) is loose, because one keyframe of the VO's map holds ~150 points and a kidnapped
//                 view shares a part of them.
//
// Fixed memory: create() sizes every buffer (keyframe slots, descriptors, points, BoW
// vectors, the database, flyvo's own ORB extractors, match and PnP scratch), so addKeyframe()
// allocates nothing. relocalise() is not allocation free: OpenCV allocates inside
// cv::solvePnPRansac on every call. Both belong on the mapper thread, never on the tracker's.
//
// Memory: per slot max_points_per_keyframe descriptors, world points and direct-index entries,
// with refine_matches a 16x16 patch and its centre for each of them, plus the database's
// max_keyframes x descriptors_per_keyframe postings.
//
// Inside (src/reloc): the keyframe store, the guided matcher, the verifier (PnP through
// pnp.h, acceptance, refinement) and the photometric refiner; this class ties them together.
//
// Capacity: when all max_keyframes slots are taken, addKeyframe() evicts the oldest keyframe
// (first added among those present), like the map normally would itself through
// removeKeyframe(); lastEvicted() names it.
//
// One owner: not thread-safe. The thread that adds keyframes also queries (or the caller
// serialises the calls).

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/reloc/orb.h"
#include "flyvo/reloc/pnp.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

struct RelocaliserConfig {
  int max_keyframes = 200;             // keyframe slots (oldest evicted when full)
  int max_points_per_keyframe = 300;   // map points described per keyframe (the first ones given)
  int descriptors_per_keyframe = 500;  // map points + extra ORB corners, for the BoW vector
  int query_features = 1000;           // ORB corners of the lost frame
  int min_keyframe_points = 20;        // a keyframe with fewer described map points is refused
  // A map point whose world position, seen from the keyframe's pose, lands farther than this
  // from its pixel (or behind the camera) is inconsistent input and is left out.
  double max_keyframe_reprojection_px = 4.0;

  int top_k = 5;               // database candidates verified per query
  float min_bow_score = 0.0f;  // candidates below this L1 score are not verified
  float ratio_test = 0.8f;     // Lowe: best < ratio * second best
  int max_hamming = 64;        // bits of 256
  // > 0: match only features under the same vocabulary node at this level (DBoW2's direct
  // index); 0: every query feature against every map point of the candidate. Level 1 (k = 10
  // nodes) compares ~10x fewer pairs than 0 and keeps ~90% of the matches on the revisit
  // kidnaps; level 2 keeps only ~65% and starts to fail queries.
  int direct_index_level = 1;
  int min_matches = 15;           // putative matches with the candidate needed before RANSAC
  int min_ransac_inliers = 12;    // RANSAC inliers needed to go on to guided matching
  int min_inliers = 30;           // final, after guided matching and refinement
  float min_inlier_ratio = 0.3f;  // inliers / putative matches, after RANSAC and at the end
  // Guided matching: the map points of this many keyframes nearest to the first pose (the
  // candidate always among them) are projected into the query; 0 turns it off (the final
  // tests then run on the candidate's own matches).
  int guided_keyframes = 15;
  double guided_radius_px = 8.0;  // search radius around each projection, level-0 pixels
  int guided_max_hamming = 64;
  float guided_ratio = 0.9f;  // best < ratio * second best among query corners in the radius
  double ransac_px = 2.0;     // RANSAC and final inlier threshold, level-0 pixels
  double max_rms_px = 1.2;    // reprojection RMS over the final inliers
  int ransac_iterations = 500;
  double ransac_confidence = 0.999;
  PnpSolver solver = PnpSolver::kAp3p;
  // Photometric refinement of the final matches (SVO's feature alignment): each keyframe keeps
  // a level-0 patch around every described map point; once a candidate has its pose, every
  // match is re-found by aligning its patch, warped affinely into the query, from the point's
  // projection, and the pose is fitted again on those positions. ORB corners sit at integer
  // pixels of 8 octaves (~1 px off); the aligned ones are sub-pixel and agree with the map's own
  // observations. Costs kPatchStore^2 bytes a map point (create() sizes it).
  bool refine_matches = true;
  double refine_max_move_px = 2.0;  // an alignment that ends farther from the projection is dropped

  // ORB settings of the queries (and the FAST threshold of the keyframes too).
  int orb_levels = 8;
  float orb_scale_factor = 1.2f;
  int orb_fast_threshold = 20;
  // The keyframes' pyramid. Its per-pixel work (FAST, the descriptor blur, resampling) is
  // most of addKeyframe(); 3 octaves of 2 span the queries' 1..3.6 with 1.31 instead of
  // 3.27 images' worth of pixels, and the extra corners come from levels 1 and 2 only, as
  // the map points already describe level 0. The map-point descriptors, the ones PnP
  // matches, are at level 0 either way; the query, at 8 x 1.2, covers every scale between.
  int keyframe_orb_levels = 3;
  float keyframe_orb_scale_factor = 2.0f;
  int keyframe_extra_min_level = 1;

  // Names the first field out of range.
  Status validate() const;
  // The ORB extractor settings of addKeyframe() and of relocalise() on `camera`'s images.
  OrbExtractorConfig keyframeOrbConfig(const CameraModel& camera) const;
  OrbExtractorConfig queryOrbConfig(const CameraModel& camera) const;
};

struct RelocResult {
  bool success = false;
  SE3 T_w_c;                      // camera to world, valid when success
  std::int64_t keyframe_id = -1;  // the keyframe that verified (or got closest), -1 if none
  int inliers = 0;
  int matches = 0;         // putative matches with that keyframe
  double bow_score = 0.0;  // its L1 score against the query
  double rms_px = 0.0;     // reprojection RMS over the inliers
  int candidates = 0;      // keyframes the database returned and that were verified
  // Static string: "ok", or why the query failed (the furthest stage any candidate reached).
  const char* reason = "not run";
};

class Relocaliser {
 public:
  // Borrows `vocabulary` for the relocaliser's lifetime (it must outlive this object).
  // `camera` is the model of the images given to addKeyframe and relocalise (level 0);
  // any distortion model works, as PnP runs on unprojected bearings.
  static Result<std::unique_ptr<Relocaliser>> create(const RelocaliserConfig& config, const Vocabulary& vocabulary,
                                                     const CameraModel& camera);
  // Bytes create() allocates for its keyframe store, over a vocabulary of `word_count` words:
  // the BoW database and the keyframes' descriptors, points and patches.
  struct StoreBytes {
    std::size_t database = 0;
    std::size_t keyframes = 0;
  };
  static StoreBytes storeBytes(const RelocaliserConfig& config, int word_count);
  Relocaliser(const Relocaliser&) = delete;
  Relocaliser& operator=(const Relocaliser&) = delete;
  ~Relocaliser();

  const RelocaliserConfig& config() const;
  int size() const;
  bool contains(std::int64_t keyframe_id) const;
  // Map points of the keyframe that got descriptors (0 if absent).
  int describedPoints(std::int64_t keyframe_id) const;
  // Id evicted by the last addKeyframe(), or -1.
  std::int64_t lastEvicted() const;

  // A keyframe of the map: its image, pose T_w_c and its map points (pixel px[i] observes
  // world point p_w[i]). Fails with a message on bad input: id < 0 or already present, image
  // size, px/p_w size mismatch, no points, fewer than min_keyframe_points describable.
  Status addKeyframe(std::int64_t keyframe_id, const ImageView8& img, const SE3& T_w_c,
                     std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w);
  void removeKeyframe(std::int64_t keyframe_id);  // the map dropped it; unknown ids are ignored
  void clear();                                   // the map was reset

  RelocResult relocalise(const ImageView8& img);
  // After a successful relocalise(): its final inliers, query pixel and world point, so the
  // caller can rebuild a local map in the same world frame and scale.
  std::span<const Eigen::Vector2d> inlierPixels() const;
  std::span<const Eigen::Vector3d> inlierPoints() const;

 private:
  struct Impl;
  explicit Relocaliser(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace flyvo::reloc
