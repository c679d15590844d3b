#pragma once
// Feature alignment (SVO stage 2): refine one feature's 2-D position in the current image
// against a reference patch already warped (affinely) into the current view, by inverse
// compositional Lucas-Kanade on translation plus a gain and bias, so a brightness change
// between the reference keyframe and the current frame does not pull the position.
// The 4x4 Hessian comes from the reference patch once; iterations only sample the current
// image. No allocation.

#include <Eigen/Core>

#include "flyvo/core/image.h"

namespace flyvo::vision {

struct Align2DConfig {
  int max_iterations = 10;
  float converge_px = 0.03f;  // stop when the position update is below this (level pixels)
};

struct Align2DResult {
  bool converged = false;
  int iterations = 0;
  float gain = 1.0f;  // I_cur ~ gain * I_ref + bias at convergence
  float bias = 0.0f;
  float rms = 0.0f;  // residual after compensation, grey levels
};

// ref_with_border: (n + 2) x (n + 2) row-major reference samples around the feature, in the
// current image's orientation and scale (e.g. warpAffinePatch with size n + 2); the
// border gives the gradients of the inner n x n patch. n is one of 4, 6, 8, 10, 12, 16 (8 in
// the tracker); other sizes return converged = false.
// *px holds the initial position in `cur` (level pixels) and receives the refined one.
Align2DResult align2D(const ImageView8& cur, const float* ref_with_border, int n, const Align2DConfig& config,
                      Eigen::Vector2f* px);

}  // namespace flyvo::vision
