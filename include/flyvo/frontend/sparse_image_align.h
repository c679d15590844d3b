#pragma once
// Sparse image alignment (SVO stage 1): the motion T_cur_ref that minimises the photometric
// error of 4x4 patches around known 3-D points, by inverse compositional Gauss-Newton on
// SE(3), coarse to fine over the two pyramids.
//
// Inverse compositional: the patch Jacobians are taken on the reference image, so they (and
// each patch's 6x6 Hessian) are computed once per level for a frame pair; an iteration only
// samples the current image. The robust weight is per patch, on the patch's RMS
// residual (Tukey), with the scale set from the median at the first iteration of each level,
// so an occluded or mismatched patch is down-weighted as a whole. All storage is sized by
// configure(); align() allocates nothing.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/pyramid.h"

namespace flyvo::frontend {

struct SparseAlignConfig {
  int max_level = 4;         // coarsest pyramid level used (clamped to the pyramid)
  int min_level = 2;         // finest level used (feature alignment refines below it)
  int max_iterations = 30;   // per level
  int max_points = 300;      // capacity
  float min_update = 1e-4f;  // stop a level when |xi| falls below this
  // Tukey's biweight on the patch RMS residual, with c = robust_scale * median patch RMS
  // (set at the first iteration of each level) but never below min_robust_c grey levels.
  // It is redescending, so a patch with a wrong depth or an occlusion gets no weight at all.
  float robust_scale = 3.0f;
  float min_robust_c = 6.0f;
};

struct SparseAlignStats {
  int iterations = 0;         // summed over levels
  int valid_patches = 0;      // at the finest level, last iteration
  float rms_residual = 0.0f;  // grey levels, finest level
  bool converged = false;
};

// d(pixel)/d(xi) of pi(exp(xi) * p) at xi = 0 for a pinhole (fx, fy), with xi = [v; w]:
// the 2x6 Jacobian of a perturbed point's projection.
Eigen::Matrix<float, 2, 6> projectionJacobian(const Eigen::Vector3f& p, float fx, float fy);
// The same for any camera, from J_pi = d(pixel)/d(p) at p (vision::CameraF::projectWithJacobian,
// the lens distortion included).
Eigen::Matrix<float, 2, 6> projectionJacobian(const Eigen::Matrix<float, 2, 3>& J_pi, const Eigen::Vector3f& p);

class SparseImageAlign {
 public:
  static constexpr int kPatchSize = 4;
  static constexpr int kPatchArea = kPatchSize * kPatchSize;

  Status configure(const SparseAlignConfig& config, const CameraModel& cam);

  // p_ref: points in the reference camera frame. *T_cur_ref is the initial guess on input
  // and the estimate on output.
  SparseAlignStats align(const vision::ImagePyramid& ref, const vision::ImagePyramid& cur,
                         std::span<const Eigen::Vector3f> p_ref, SE3* T_cur_ref);

  // For tests: precomputes level `level` and returns the stored Jacobian row of pixel k
  // (row-major in the patch) of point i; false if the patch was not visible.
  bool referenceJacobian(const vision::ImagePyramid& ref, std::span<const Eigen::Vector3f> p_ref, int level, int i,
                         int k, Eigen::Matrix<float, 1, 6>* J);

 private:
  // A patch's photometric Jacobian is [gx gy] J_proj (16x2 times 2x6): its Hessian is
  // J_proj^T G J_proj with G the 2x2 gradient tensor, and J^T r is J_proj^T [gx.r; gy.r].
  // Kept factored, the per-patch sums are over 2 gradient columns, not 6 Jacobian columns.
  using Matrix6f = Eigen::Matrix<float, 6, 6>;
  using Matrix26f = Eigen::Matrix<float, 2, 6>;

  void precompute(const ImageView8& ref, std::span<const Eigen::Vector3f> p_ref, int level);
  // Samples every visible patch at (R, t) in `cur` and keeps the residuals and RMS of those
  // inside the image; returns their count. One pass serves both the median that sets the
  // robust scale and the weighted sums, so the first iteration of a level samples only once.
  int evaluate(const ImageView8& cur, std::span<const Eigen::Vector3f> p_ref, int level, const Eigen::Matrix3f& R,
               const Eigen::Vector3f& t);
  // Median RMS of the m patches evaluate() kept.
  float medianRms(int m);
  // Returns the weighted cost of the m kept patches and fills H, b; valid count in *n_valid.
  float accumulate(int m, float robust_c, Matrix6f* H, Eigen::Matrix<float, 6, 1>* b, int* n_valid, float* rms);

  SparseAlignConfig config_;
  std::array<vision::CameraF, vision::ImagePyramid::kMaxLevels> cam_;  // per level
  std::vector<Matrix26f, Eigen::aligned_allocator<Matrix26f>> jac_proj_;
  std::vector<float> grad_;  // max_points * 2 * kPatchArea: gx then gy of each patch
  std::vector<Matrix6f, Eigen::aligned_allocator<Matrix6f>> hessian_;
  std::vector<float> ref_patch_;       // max_points * kPatchArea
  std::vector<std::uint8_t> visible_;  // reference patch inside the image at this level
  // What evaluate() kept, compacted: point index, residuals (kPatchArea each) and RMS.
  std::vector<int> kept_;
  std::vector<float> residual_;
  std::vector<float> patch_rms_;
  std::vector<float> scratch_;  // a copy of patch_rms_ for the median's partial sort
};

}  // namespace flyvo::frontend
