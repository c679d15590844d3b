#pragma once
// RelocaliserConfig's keys (flyvo/config/param.h). The ORB settings are checked by
// OrbExtractorConfig::validate() when the relocaliser is created.

#include "flyvo/config/param.h"
#include "flyvo/reloc/relocaliser.h"

namespace flyvo::reloc {

// The keyframe store and the database hold max_keyframes x descriptors_per_keyframe entries
// (a descriptor, a world point and a patch each: a few hundred bytes); the budget caps them
// together, which neither range can do alone.
inline constexpr double kMaxStoredDescriptors = 1'000'000;

template <class V, class C>
requires config::Describes<C, RelocaliserConfig>
void visitParams(V& v, C& c) {
  constexpr bool open = true;
  v(c.max_keyframes, {.key = "max_keyframes", .lo = 1, .hi = 100000, .help = "oldest evicted when full"});
  v(c.max_points_per_keyframe,
    {.key = "max_points_per_keyframe", .lo = 4, .hi = 10000, .help = "map points described a keyframe"});
  v(c.descriptors_per_keyframe,
    {.key = "descriptors_per_keyframe", .lo = 4, .hi = 20000, .help = "at least max_points_per_keyframe"});
  v(c.query_features, {.key = "query_features", .lo = 4, .hi = 20000, .help = "ORB corners of the lost frame"});
  v(c.min_keyframe_points,
    {.key = "min_keyframe_points", .lo = 4, .hi = 10000, .help = "at most max_points_per_keyframe"});
  v(c.max_keyframe_reprojection_px, {.key = "max_keyframe_reprojection_px",
                                     .lo = 0.0,
                                     .lo_open = open,
                                     .unit = "px",
                                     .help = "a map point reprojecting farther is left out"});
  v(c.top_k, {.key = "top_k", .lo = 1, .hi = 100, .help = "database candidates verified a query"});
  v(c.min_bow_score,
    {.key = "min_bow_score", .lo = 0.0, .hi = 1.0, .help = "candidates below this score are not verified"});
  v(c.ratio_test,
    {.key = "ratio_test", .lo = 0.0, .hi = 1.0, .lo_open = open, .help = "Lowe: best < this x second best"});
  v(c.max_hamming, {.key = "max_hamming", .lo = 0, .hi = 256, .unit = "bits", .help = "descriptor distance at most"});
  v(c.direct_index_level, {.key = "direct_index_level", .lo = 0, .hi = 8, .help = "0: match against every point"});
  v(c.min_matches, {.key = "min_matches", .lo = 4, .hi = 20000, .help = "at most query_features"});
  v(c.min_ransac_inliers, {.key = "min_ransac_inliers", .lo = 4, .hi = 20000, .help = "at most min_matches"});
  v(c.min_inliers, {.key = "min_inliers", .lo = 4, .hi = 20000, .help = "from min_ransac_inliers to query_features"});
  v(c.min_inlier_ratio, {.key = "min_inlier_ratio", .lo = 0.0, .hi = 1.0, .help = "inliers / putative matches"});
  v(c.guided_keyframes, {.key = "guided_keyframes", .lo = 0, .hi = 1000, .help = "0: no guided matching"});
  v(c.guided_radius_px, {.key = "guided_radius_px",
                         .lo = 0.0,
                         .hi = 64.0,
                         .lo_open = open,
                         .unit = "px",
                         .help = "guided search radius around each projection"});
  v(c.guided_max_hamming,
    {.key = "guided_max_hamming", .lo = 0, .hi = 256, .unit = "bits", .help = "guided match distance at most"});
  v(c.guided_ratio,
    {.key = "guided_ratio", .lo = 0.0, .hi = 1.0, .lo_open = open, .help = "guided: best < this x second best"});
  v(c.ransac_px,
    {.key = "ransac_px", .lo = 0.0, .lo_open = open, .unit = "px", .help = "RANSAC and final inlier threshold"});
  v(c.max_rms_px, {.key = "max_rms_px",
                   .lo = 0.0,
                   .lo_open = open,
                   .unit = "px",
                   .help = "reprojection RMS over the final inliers at most"});
  v(c.ransac_iterations, {.key = "ransac_iterations", .lo = 1, .hi = 100000, .help = "RANSAC iterations at most"});
  v(c.ransac_confidence,
    {.key = "ransac_confidence", .lo = 0.0, .hi = 1.0, .lo_open = open, .hi_open = open, .help = "RANSAC confidence"});
  // Off keeps no patches and leaves the relocalised pose on the ORB corners, less precise.
  v(c.refine_matches, {.key = "refine_matches", .help = "align the final matches photometrically"});
  v(c.refine_max_move_px, {.key = "refine_max_move_px",
                           .lo = 0.0,
                           .lo_open = open,
                           .unit = "px",
                           .help = "an alignment that moves farther is dropped"});
  v.rule(c.descriptors_per_keyframe >= c.max_points_per_keyframe, "descriptors_per_keyframe",
         c.descriptors_per_keyframe, "must not be below max_points_per_keyframe", c.max_points_per_keyframe);
  v.rule(static_cast<double>(c.max_keyframes) * c.descriptors_per_keyframe <= kMaxStoredDescriptors, "max_keyframes",
         c.max_keyframes, "times descriptors_per_keyframe is over the keyframe store's budget of descriptors",
         kMaxStoredDescriptors);
  v.rule(c.min_keyframe_points <= c.max_points_per_keyframe, "min_keyframe_points", c.min_keyframe_points,
         "must not be above max_points_per_keyframe", c.max_points_per_keyframe);
  v.rule(c.min_matches <= c.query_features, "min_matches", c.min_matches, "must not be above query_features",
         c.query_features);
  v.rule(c.min_ransac_inliers <= c.min_matches, "min_ransac_inliers", c.min_ransac_inliers,
         "must not be above min_matches", c.min_matches);
  v.rule(c.min_inliers >= c.min_ransac_inliers, "min_inliers", c.min_inliers, "must not be below min_ransac_inliers",
         c.min_ransac_inliers);
  v.rule(c.min_inliers <= c.query_features, "min_inliers", c.min_inliers, "must not be above query_features",
         c.query_features);
}

}  // namespace flyvo::reloc
