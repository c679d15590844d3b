#pragma once
// InitializerConfig's keys (flyvo/config/param.h).

#include "flyvo/config/param.h"
#include "flyvo/initializer/initializer.h"

namespace flyvo::initializer {

template <class V, class C>
requires config::Describes<C, InitializerConfig>
void visitParams(V& v, C& c) {
  constexpr bool open = true;
  v(c.fast_threshold, {.key = "fast_threshold",
                       .lo = 1,
                       .hi = 254,
                       .unit = "grey levels",
                       .help = "FAST threshold of the reference corners"});
  v(c.cell_px, {.key = "cell_px", .lo = 4, .hi = 500, .unit = "px", .help = "grid cell edge, one corner a cell"});
  v(c.max_corners, {.key = "max_corners", .lo = 8, .hi = 10000, .help = "reference corners at most"});
  v(c.border_px,
    {.key = "border_px", .lo = 0, .hi = 1000, .unit = "px", .help = "no corners closer to the image border"});
  v(c.klt_window_px, {.key = "klt_window_px", .lo = 5, .hi = 101, .unit = "px", .help = "odd"});
  v(c.klt_levels, {.key = "klt_levels", .lo = 0, .hi = 8, .help = "KLT pyramid levels"});
  v(c.klt_iterations, {.key = "klt_iterations", .lo = 1, .hi = 1000, .help = "KLT iterations a level"});
  v(c.klt_forward_backward_px, {.key = "klt_forward_backward_px", .lo = 0.0, .unit = "px", .help = "0 disables"});
  v(c.min_tracks, {.key = "min_tracks", .lo = 8, .hi = 10000, .help = "fewer: restart from the current frame"});
  v(c.min_median_disparity_px, {.key = "min_median_disparity_px",
                                .lo = 0.0,
                                .lo_open = open,
                                .unit = "px",
                                .help = "median disparity before a model is fitted"});
  v(c.ransac_threshold_px,
    {.key = "ransac_threshold_px", .lo = 0.0, .lo_open = open, .unit = "px", .help = "RANSAC inlier threshold"});
  v(c.ransac_confidence,
    {.key = "ransac_confidence", .lo = 0.0, .hi = 1.0, .lo_open = open, .hi_open = open, .help = "RANSAC confidence"});
  v(c.ransac_iterations, {.key = "ransac_iterations", .lo = 1, .hi = 100000, .help = "RANSAC iterations at most"});
  v(c.homography_ratio, {.key = "homography_ratio",
                         .lo = 0.0,
                         .hi = 1.0,
                         .lo_open = open,
                         .hi_open = open,
                         .help = "R_H above this: homography"});
  v(c.prefer_facing_plane,
    {.key = "prefer_facing_plane", .help = "ambiguous homography: take the plane facing the camera"});
  v(c.min_inliers, {.key = "min_inliers", .lo = 8, .hi = 10000, .help = "triangulated points that pass every check"});
  v(c.min_good_ratio,
    {.key = "min_good_ratio", .lo = 0.0, .hi = 1.0, .lo_open = open, .help = "good points / model inliers"});
  v(c.min_median_parallax_deg, {.key = "min_median_parallax_deg",
                                .lo = 0.0,
                                .lo_open = open,
                                .unit = "deg",
                                .help = "median triangulation angle of the good points"});
  v(c.restart_disparity_factor, {.key = "restart_disparity_factor",
                                 .lo = 1.0,
                                 .lo_open = open,
                                 .help = "a failed fit beyond this x min_median_disparity_px restarts"});
  v(c.height_above_ground_m, {.key = "height_above_ground_m", .lo = 0.0, .unit = "m", .help = "0: unknown"});
  v(c.map_median_depth,
    {.key = "map_median_depth", .lo = 0.0, .lo_open = open, .help = "median depth of the first map (no height given)"});
  v.rule(c.klt_window_px % 2 == 1, "klt_window_px", c.klt_window_px, "must be odd");
}

}  // namespace flyvo::initializer
