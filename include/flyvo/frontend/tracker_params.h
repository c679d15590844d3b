#pragma once
// TrackerConfig's keys (flyvo/config/param.h): the tracker's own and those of the stage
// configs it holds. The depth filter describes its own (flyvo/mapping/depth_filter_params.h).

#include "flyvo/config/param.h"
#include "flyvo/frontend/tracker.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::frontend {

template <class V, class C>
requires config::Describes<C, TrackerConfig>
void visitParams(V& v, C& c) {
  constexpr int kLevels = vision::ImagePyramid::kMaxLevels;
  v(c.pyramid_levels, {.key = "pyramid_levels", .lo = 2, .hi = kLevels, .help = "image pyramid levels"});
  v(c.min_inliers, {.key = "min_inliers", .lo = 6, .hi = 10000, .help = "fewer after pose refinement: lost"});
  v(c.min_init_points, {.key = "min_init_points", .lo = 6, .hi = 100000, .help = "a smaller bootstrap is refused"});
  v(c.max_refined_points, {.key = "max_refined_points", .lo = 0, .hi = 10000, .help = "points refined a frame"});
  v(c.refine_iterations, {.key = "refine_iterations", .lo = 0, .hi = 100, .help = "structure refinement iterations"});
  v(c.keyframe_distance_ratio, {.key = "keyframe_distance_ratio",
                                .lo = 1e-4,
                                .hi = 10.0,
                                .unit = "x scene depth (keyframe_depth_quantile)",
                                .help = "view change from every keyframe that makes a new one"});
  v(c.keyframe_depth_quantile, {.key = "keyframe_depth_quantile",
                                .lo = 0.0,
                                .hi = 0.5,
                                .help = "quantile of the tracked depths keyframe_distance_ratio scales"});
  v(c.keyframe_rotation_weight, {.key = "keyframe_rotation_weight",
                                 .lo = 0.0,
                                 .hi = 100.0,
                                 .unit = "x scene depth a radian",
                                 .help = "optical-axis turn counted as distance"});
  v(c.seed_min_depth_ratio, {.key = "seed_min_depth_ratio",
                             .lo = 0.0,
                             .hi = 1.0,
                             .lo_open = true,
                             .unit = "x nearest tracked depth",
                             .help = "nearest depth a new seed searches"});
  v(c.constant_velocity_prior, {.key = "constant_velocity_prior", .help = "start alignment from the last motion"});
  v(c.use_depth_filter, {.key = "use_depth_filter", .help = "seed new keyframes into the depth filter"});
  v(c.resample_to_pinhole, {.key = "resample_to_pinhole", .help = "off: track on the raw image via the lens model"});
  v(c.use_lens_rim, {.key = "use_lens_rim", .help = "distorted camera: track out to the lens rim"});
  v(c.max_converged_per_frame,
    {.key = "max_converged_per_frame", .lo = 1, .hi = 100000, .help = "converged seeds turned into points a frame"});
  v(c.reproject.max_features, {.key = "max_features", .lo = 10, .hi = 10000, .help = "matches a frame at most"});
  v(c.detector.max_corners, {.key = "max_corners", .lo = 10, .hi = 10000, .help = "corners a keyframe at most"});
  v(c.align.max_level,
    {.key = "align.max_level", .lo = 0, .hi = kLevels - 1, .help = "coarsest level of sparse alignment"});
  v(c.align.min_level,
    {.key = "align.min_level", .lo = 0, .hi = kLevels - 1, .help = "finest level of sparse alignment"});
  v(c.align.max_iterations, {.key = "align.max_iterations", .lo = 1, .hi = 1000, .unit = "a level"});
  v(c.align.max_points, {.key = "align.max_points", .lo = 10, .hi = 100000, .help = "sparse alignment points at most"});
  v(c.align.robust_scale,
    {.key = "align.robust_scale", .lo = 0.1, .hi = 100.0, .unit = "x median patch RMS", .help = "Tukey's c"});
  v(c.align.min_robust_c,
    {.key = "align.min_robust_c", .lo = 0.0, .hi = 255.0, .unit = "grey levels", .help = "Tukey c at least"});
  v(c.reproject.cell_px,
    {.key = "reproject.cell_px", .lo = 4, .hi = 1000, .unit = "px", .help = "grid cell edge of the reprojection"});
  v(c.reproject.max_candidates_per_cell,
    {.key = "reproject.max_candidates_per_cell", .lo = 1, .hi = 100, .help = "alignment attempts a cell"});
  v(c.reproject.border_px, {.key = "reproject.border_px",
                            .lo = 4,
                            .hi = 1000,
                            .unit = "px",
                            .help = "candidates nearer the edge are skipped"});
  v(c.reproject.max_align_rms, {.key = "reproject.max_align_rms",
                                .lo = 0.1,
                                .hi = 255.0,
                                .unit = "grey levels",
                                .help = "feature alignment residual above this: refused"});
  v(c.reproject.min_gain,
    {.key = "reproject.min_gain", .lo = 0.01, .hi = 1.0, .help = "photometric gain below this: refused"});
  v(c.reproject.max_gain,
    {.key = "reproject.max_gain", .lo = 1.0, .hi = 100.0, .help = "photometric gain above this: refused"});
  v(c.reproject.max_failures, {.key = "reproject.max_failures",
                               .lo = 1,
                               .hi = 100000,
                               .help = "a point failing this often (3x its successes) is removed"});
  v(c.pose.iterations, {.key = "pose.iterations", .lo = 1, .hi = 1000, .help = "pose refinement iterations"});
  v(c.pose.huber_px,
    {.key = "pose.huber_px", .lo = 0.01, .hi = 100.0, .unit = "px", .help = "Huber threshold at level 0"});
  v(c.pose.outlier_px,
    {.key = "pose.outlier_px", .lo = 0.01, .hi = 100.0, .unit = "px", .help = "final error above this: outlier"});
  v(c.detector.cell_px, {.key = "detector.cell_px", .lo = 4, .hi = 1000, .unit = "px", .help = "FAST grid cell edge"});
  v(c.detector.threshold,
    {.key = "detector.threshold", .lo = 1, .hi = 254, .unit = "grey levels", .help = "FAST threshold"});
  v(c.detector.levels,
    {.key = "detector.levels", .lo = 1, .hi = kLevels, .help = "pyramid levels searched for corners"});
  v(c.detector.min_score,
    {.key = "detector.min_score", .lo = 0.0, .hi = 1e6, .help = "Shi-Tomasi score below this: dropped"});
  v(c.map.max_keyframes, {.key = "map.max_keyframes", .lo = 2, .hi = 10000, .help = "keyframes in the map at most"});
  v(c.map.max_points, {.key = "map.max_points", .lo = 10, .hi = 1000000, .help = "map points at most"});
  v(c.map.max_points_per_keyframe,
    {.key = "map.max_points_per_keyframe", .lo = 10, .hi = 100000, .help = "points a keyframe at most"});
  v(c.motion_model, {.key = "motion_model",
                     .help = "planar: a ground robot over flat ground",
                     .kind = config::Kind::kChoice,
                     .choices = kMotionModelNames});
  v(c.planar.camera_height_m, {.key = "planar.camera_height_m",
                               .lo = 0.0,
                               .hi = 100.0,
                               .unit = "m",
                               .help = "camera over the ground; 0: the calibration's T_body_cam z"});
  v(c.planar.prior_weight, {.key = "planar.prior_weight",
                            .lo = 0.0,
                            .hi = 1e9,
                            .unit = "x one point",
                            .help = "pull of the height and tilt prior; 0: free 6 DoF"});
  v(c.planar.keyframe_overlap, {.key = "planar.keyframe_overlap",
                                .lo = 0.0,
                                .hi = 1.0,
                                .help = "ground overlap with the nearest keyframe below this: new keyframe"});
  v.rule(c.align.max_level < c.pyramid_levels, "align.max_level", c.align.max_level, "must be below pyramid_levels",
         c.pyramid_levels);
}

}  // namespace flyvo::frontend
