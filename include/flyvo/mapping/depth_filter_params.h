#pragma once
// DepthFilterConfig's keys (flyvo/config/param.h).

#include "flyvo/config/param.h"
#include "flyvo/mapping/depth_filter.h"

namespace flyvo::mapping {

template <class V, class C>
requires config::Describes<C, DepthFilterConfig>
void visitParams(V& v, C& c) {
  v(c.capacity, {.key = "capacity", .lo = 1, .hi = 100000, .help = "seeds held at most"});
  v(c.max_search_level,
    {.key = "max_search_level", .lo = 0, .hi = 5, .help = "coarsest pyramid level the epipolar search may use"});
  v(c.pixel_noise, {.key = "pixel_noise",
                    .lo = 0.0,
                    .hi = config::kNoLimit,
                    .lo_open = true,
                    .hi_open = true,
                    .unit = "px",
                    .help = "measurement error along the epipolar line"});
  v(c.convergence_ratio, {.key = "convergence_ratio",
                          .lo = 0.0,
                          .hi = config::kNoLimit,
                          .lo_open = true,
                          .hi_open = true,
                          .help = "converged once sigma < depth range / this"});
  v(c.min_converged_inlier_ratio,
    {.key = "min_converged_inlier_ratio", .lo = 0.0, .hi = 1.0, .hi_open = true, .help = "at least min_inlier_ratio"});
  v(c.min_inlier_ratio, {.key = "min_inlier_ratio",
                         .lo = 0.0,
                         .hi = 1.0,
                         .lo_open = true,
                         .hi_open = true,
                         .help = "inlier ratio below this: outlier, removed"});
  v(c.zmssd_threshold_per_pixel,
    {.key = "zmssd_threshold_per_pixel", .lo = 0.0, .lo_open = true, .help = "best ZMSSD / 64 above this: no match"});
  v(c.epipolar_step_px, {.key = "epipolar_step_px",
                         .lo = 0.0,
                         .hi = 10.0,
                         .lo_open = true,
                         .unit = "px",
                         .help = "search step along the line, search-level pixels"});
  v(c.max_epipolar_length_px, {.key = "max_epipolar_length_px",
                               .lo = 0.0,
                               .lo_open = true,
                               .unit = "px",
                               .help = "longer segments (level 0) are not searched"});
  v(c.min_baseline_ratio, {.key = "min_baseline_ratio",
                           .lo = 0.0,
                           .hi = config::kNoLimit,
                           .hi_open = true,
                           .help = "no update while the baseline is below this x the seed depth"});
  v(c.subpixel_iterations,
    {.key = "subpixel_iterations", .lo = 1, .hi = 100, .help = "sub-pixel refinement iterations"});
  v(c.subpixel_convergence_px, {.key = "subpixel_convergence_px",
                                .lo = 0.0,
                                .lo_open = true,
                                .unit = "px",
                                .help = "sub-pixel refinement stops below this step"});
  v(c.template_reuse_tolerance, {.key = "template_reuse_tolerance",
                                 .lo = 0.0,
                                 .hi = config::kNoLimit,
                                 .hi_open = true,
                                 .help = "template warp change that still reuses the last template; 0: never"});
  v.rule(c.min_converged_inlier_ratio >= c.min_inlier_ratio, "min_converged_inlier_ratio", c.min_converged_inlier_ratio,
         "must not be below min_inlier_ratio", c.min_inlier_ratio);
}

}  // namespace flyvo::mapping
