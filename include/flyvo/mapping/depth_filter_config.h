#pragma once
// The depth filter's parameters: the seed store's, the epipolar search's and the
// convergence test's.

#include "flyvo/core/status.h"

namespace flyvo::mapping {

struct DepthFilterConfig {
  int capacity = 2000;       // seeds held at most
  int max_search_level = 3;  // coarsest pyramid level the epipolar search may use
  double pixel_noise = 1.0;  // measurement error along the epipolar line, pixels
  // Converged once sqrt(sigma2) < z_range / convergence_ratio (SVO's seed_convergence_sigma2_thresh).
  double convergence_ratio = 200.0;
  // ... and only with a / (a + b) above this (Vogiatzis & Hernandez's eta_inlier). The
  // search window mu +- 2 sigma makes false matches look like inliers to the mixture once
  // sigma is small, so the variance alone cannot tell a consistent seed from a lucky one;
  // the failed searches in between keep the inlier ratio of a bad seed low.
  double min_converged_inlier_ratio = 0.6;
  double min_inlier_ratio = 0.2;              // a / (a + b) below this: outlier, removed
  double zmssd_threshold_per_pixel = 2000.0;  // best ZMSSD / 64 above this: no match
  double epipolar_step_px = 0.7;              // search step along the line, search-level pixels
  double max_epipolar_length_px = 1000.0;     // longer segments (level 0) are not searched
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

}  // namespace flyvo::mapping
