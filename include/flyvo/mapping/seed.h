#pragma once
// A seed of the depth filter and its pure maths: the inverse-depth Gaussian x Beta
// inlier/outlier model of Vogiatzis & Hernandez ("Video-based, real-time multi-view stereo",
// IVC 2011) as SVO uses it. Nothing here holds state: every function maps its arguments to
// its result, so the filter's arithmetic is testable on its own.
//
// Pose convention: T_w_ref maps reference-camera points into the world; T_ref_cur maps
// current-camera points into the reference camera.

#include <array>
#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/frame_id.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"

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
  // Offset (ref-level pixels) of the rays n_right and n_down from the corner: the finite
  // difference step of the search's affine warp.
  static constexpr double kRayOffsetPx = 4.0;

  SeedState state;
  std::uint64_t id = 0;  // unique, increasing in creation order
  FrameId ref_keyframe_id;
  SE3 T_w_ref;                                       // reference keyframe pose at seed creation
  Eigen::Vector3d f_ref = Eigen::Vector3d::UnitZ();  // unit bearing, reference camera
  Eigen::Vector2d px_ref = Eigen::Vector2d::Zero();  // level-0 pixel in the reference image
  int level = 0;                                     // pyramid level the corner was found at
  int n_updates = 0;                                 // successful measurements
  // A block of the reference keyframe's level-`level` image around the corner, copied
  // unchanged so the keyframe image need not outlive the seed. patch_center is the corner
  // position in this block's pixel coordinates.
  std::array<std::uint8_t, kRefPatchSize * kRefPatchSize> ref_patch{};
  Eigen::Vector2f patch_center = Eigen::Vector2f::Zero();
  // The reference rays kRayOffsetPx ref-level pixels right of and below the corner, on the
  // z = 1 plane: the affine warp of every search projects them, and unprojecting them once
  // here keeps a distorted camera's iterative unprojection out of the per-frame work.
  Eigen::Vector3d n_right = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d n_down = Eigen::Vector3d::UnitZ();

  ImageView8 refPatchView() const { return {ref_patch.data(), kRefPatchSize, kRefPatchSize, kRefPatchSize}; }
};

// A pixel to start a seed from, as found by the front end's corner detector.
struct SeedPixel {
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  // level 0
  int level = 0;
};

// The Vogiatzis-Hernandez update of one seed with an inverse-depth measurement x (1/m)
// of variance tau2 (1/m^2): the posterior of a Gaussian x Beta prior under the mixture
// likelihood pi N(x | rho, tau2) + (1 - pi) U(x), projected back onto Gaussian x Beta by
// moment matching. Returns `s` unchanged if tau2 or the state is not usable (non-positive or
// non-finite variances, zero evidence).
[[nodiscard]] SeedState updateSeed(const SeedState& s, double x, double tau2);

// Depth uncertainty (m) of a point at depth z (m) along the reference bearing f_ref, from an
// angular error of px_error_angle (rad) on the current ray: the depth change that moves the
// current ray by that angle (SVO's computeTau).
[[nodiscard]] double computeTau(const SE3& T_ref_cur, const Eigen::Vector3d& f_ref, double z, double px_error_angle);

// Variance in inverse depth (1/m^2) equivalent to depth +- tau around z.
[[nodiscard]] double inverseDepthVariance(double z, double tau);

// The angle one pixel of noise subtends for this camera (rad).
[[nodiscard]] double pixelErrorAngle(const CameraModel& camera, double pixel_noise);

// Initial state for a new seed (SVO): mu = 1 / depth_mean, z_range = 1 / depth_min,
// sigma2 = z_range^2 / 36, a = b = 10.
[[nodiscard]] SeedState initialSeedState(double depth_mean, double depth_min);

// Builds a seed for a corner of a keyframe seen by `camera`. `pyramid` holds the keyframe's
// levels (level i half the size of level i-1, as vision::ImagePyramid makes them). Fails when
// the corner is too close to the border for the reference patch or cannot be unprojected.
// Leaves seed->id to the caller.
[[nodiscard]] bool makeSeed(const CameraModel& camera, FrameId keyframe_id, const SE3& T_w_ref,
                            std::span<const ImageView8> pyramid, const SeedPixel& pixel, double depth_mean,
                            double depth_min, Seed* seed);

}  // namespace flyvo::mapping
