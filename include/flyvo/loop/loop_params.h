#pragma once
// The loop_closure section (flyvo/config/param.h): on or off, and the detector's keys.

#include "flyvo/config/param.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/loop/loop_detector.h"
#include "flyvo/loop/pose_graph_params.h"

namespace flyvo::loop {

template <class V, class C>
requires config::Describes<C, LoopDetectorConfig>
void visitParams(V& v, C& c) {
  constexpr bool open = true;
  v(c.max_keyframes, {.key = "max_keyframes", .lo = 2, .hi = 100000, .help = "keyframes kept; oldest evicted"});
  v(c.max_points_per_keyframe,
    {.key = "max_points_per_keyframe", .lo = 4, .hi = 10000, .help = "map points described a keyframe"});
  v(c.descriptors_per_keyframe,
    {.key = "descriptors_per_keyframe", .lo = 4, .hi = 20000, .help = "map points + extra corners, for BoW"});
  v(c.min_keyframe_points, {.key = "min_keyframe_points", .lo = 4, .hi = 10000, .help = "fewer: not indexed"});
  v(c.exclude_recent_keyframes,
    {.key = "exclude_recent_keyframes", .lo = 0, .hi = 100000, .help = "newest keyframes never searched"});
  v(c.exclude_recent_s,
    {.key = "exclude_recent_s", .lo = 0.0, .hi = 3600.0, .unit = "s", .help = "younger keyframes never searched"});
  v(c.top_k, {.key = "top_k", .lo = 1, .hi = 100, .help = "database candidates a keyframe"});
  v(c.min_bow_score, {.key = "min_bow_score", .lo = 0.0, .hi = 1.0, .help = "L1 score at least"});
  v(c.min_relative_score,
    {.key = "min_relative_score", .lo = 0.0, .hi = 10.0, .help = "x the score against the previous keyframe"});
  v(c.island_gap_s,
    {.key = "island_gap_s", .lo = 0.0, .hi = 3600.0, .unit = "s", .help = "keyframes this close form an island"});
  v(c.min_consistent,
    {.key = "min_consistent", .lo = 0, .hi = 100, .help = "consecutive keyframes agreeing before geometry"});
  v(c.verify_candidates, {.key = "verify_candidates", .lo = 1, .hi = 100, .help = "islands verified a keyframe"});
  v(c.ratio_test,
    {.key = "ratio_test", .lo = 0.0, .hi = 1.0, .lo_open = open, .help = "Lowe: best < this x second best"});
  v(c.max_hamming, {.key = "max_hamming", .lo = 0, .hi = 256, .unit = "bits"});
  v(c.min_matches, {.key = "min_matches", .lo = 3, .hi = 10000, .help = "putative matches before RANSAC"});
  v(c.ransac_iterations, {.key = "ransac_iterations", .lo = 1, .hi = 100000});
  v(c.ransac_px, {.key = "ransac_px", .lo = 0.0, .lo_open = open, .unit = "px", .help = "in both keyframes"});
  v(c.neighbour_keyframes,
    {.key = "neighbour_keyframes", .lo = 0, .hi = 100, .help = "candidate's neighbours each side, guided"});
  v(c.guided_radius_px, {.key = "guided_radius_px", .lo = 0.0, .hi = 64.0, .lo_open = open, .unit = "px"});
  v(c.guided_max_hamming, {.key = "guided_max_hamming", .lo = 0, .hi = 256, .unit = "bits"});
  v(c.min_inliers, {.key = "min_inliers", .lo = 3, .hi = 10000, .help = "after guided matching"});
  v(c.min_inlier_ratio, {.key = "min_inlier_ratio", .lo = 0.0, .hi = 1.0, .help = "inliers / guided matches"});
  v(c.max_rms_px, {.key = "max_rms_px", .lo = 0.0, .lo_open = open, .unit = "px", .help = "over the inliers"});
  v(c.max_translation_sigma, {.key = "max_translation_sigma",
                              .lo = 0.0,
                              .lo_open = open,
                              .unit = "x median depth",
                              .help = "the similarity's translation std at most"});
  v(c.max_rotation_sigma_deg, {.key = "max_rotation_sigma_deg",
                               .lo = 0.0,
                               .lo_open = open,
                               .unit = "deg",
                               .help = "the similarity's rotation std at most"});
  v(c.gate_sigmas, {.key = "gate_sigmas", .lo = 0.0, .lo_open = open, .help = "prior gate, standard deviations"});
  v(c.gate_max_sigma_m,
    {.key = "gate_max_sigma_m", .lo = 0.0, .unit = "m", .help = "a less certain prior searches globally"});
  v(c.orb_levels, {.key = "orb_levels", .lo = 1, .hi = 16});
  v(c.orb_scale_factor, {.key = "orb_scale_factor", .lo = 1.0, .hi = 4.0, .lo_open = open});
  v(c.orb_fast_threshold, {.key = "orb_fast_threshold", .lo = 1, .hi = 255});
  v(c.orb_extra_min_level, {.key = "orb_extra_min_level", .lo = 0, .hi = 15});
  v.rule(c.descriptors_per_keyframe >= c.max_points_per_keyframe, "descriptors_per_keyframe",
         c.descriptors_per_keyframe, "must not be below max_points_per_keyframe", c.max_points_per_keyframe);
  v.rule(c.min_keyframe_points <= c.max_points_per_keyframe, "min_keyframe_points", c.min_keyframe_points,
         "must not be above max_points_per_keyframe", c.max_points_per_keyframe);
  v.rule(c.max_points_per_keyframe <= 512, "max_points_per_keyframe", c.max_points_per_keyframe,
         "must not be above the Sim(3) fit's", 512);
  v.rule(c.min_inliers >= 3, "min_inliers", c.min_inliers, "must be at least", 3);
}

template <class V, class C>
requires config::Describes<C, LoopClosureConfig>
void visitParams(V& v, C& c) {
  v(c.enabled, {.key = "enabled", .help = "off: the odometry as it is, bit for bit"});
  visitParams(v, c.detector);
  v.section("pose_graph", c.pose_graph);
}

}  // namespace flyvo::loop
