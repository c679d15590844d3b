#pragma once
// Patch extraction, plain and affinely warped, for the direct stages: sparse image alignment
// (4x4), feature alignment and the depth filter's epipolar search (8x8). A patch of size n is
// sampled at offsets (k - (n - 1) / 2), k = 0..n-1, around its centre, so it is symmetric.
// Output is row-major float, n*n values, into a buffer the caller owns. No allocation.

#include <Eigen/Core>

#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"

namespace flyvo {
struct CameraModel;
}

namespace flyvo::vision {

// Axis-aligned patch centred at (u, v). Returns false (and leaves `out` unspecified) when
// any sample would fall outside the image.
bool extractPatch(const ImageView8& img, float u, float v, int size, float* out);

// Patch whose pixel at offset d (in the target image's pixel units) is sampled from `img`
// at px + A_src_dst * d. A_src_dst maps target offsets to source offsets; identity gives
// extractPatch. Returns false when any sample falls outside `img`.
bool warpAffinePatch(const ImageView8& img, const Eigen::Matrix2f& A_src_dst, const Eigen::Vector2f& px, int size,
                     float* out);

// The local affine map A_cur_ref (level-0 pixel offsets in the reference image to level-0
// pixel offsets in the current image) of the surface around a point seen at px_ref at
// depth depth_ref (metres along z of the reference camera), for a fronto-parallel patch.
// Computed from the images of px_ref +- half_patch_px along u and v. Pinhole model only
// (distortion is ignored): returns false if a neighbour projects behind the camera.
bool affineWarpPinhole(const CameraModel& cam, const Eigen::Vector2d& px_ref, double depth_ref, const SE3& T_cur_ref,
                       double half_patch_px, Eigen::Matrix2d* A_cur_ref);

// The pyramid level at which a patch warped by A_cur_ref (level 0 to level 0) is closest to
// unit scale in the reference: 0 for |det| <= 3, each level halving the area.
int bestSearchLevel(const Eigen::Matrix2d& A_cur_ref, int max_level);

}  // namespace flyvo::vision
