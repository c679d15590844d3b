#include "flyvo/vision/patch.h"

#include <cmath>

#include "flyvo/camera/camera_model.h"
#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"

namespace flyvo::vision {

bool extractPatch(const ImageView8& img, float u, float v, int size, float* out) {
  const float half = 0.5f * static_cast<float>(size - 1);
  const float u0 = u - half;
  const float v0 = v - half;
  if (!isInsideForInterpolation(img, u0, v0) ||
      !isInsideForInterpolation(img, u0 + static_cast<float>(size - 1), v0 + static_cast<float>(size - 1))) {
    return false;
  }
  // One set of bilinear weights serves the whole axis-aligned patch.
  const int x0 = static_cast<int>(std::floor(u0));
  const int y0 = static_cast<int>(std::floor(v0));
  const float fx = u0 - static_cast<float>(x0);
  const float fy = v0 - static_cast<float>(y0);
  sampleBilinear(img.data + y0 * img.stride + x0, img.stride, BilinearWeights::of(fx, fy), size, size, out);
  return true;
}

bool warpAffinePatch(const ImageView8& img, const Eigen::Matrix2f& A_src_dst, const Eigen::Vector2f& px, int size,
                     float* out) {
  const float half = 0.5f * static_cast<float>(size - 1);
  // The patch is convex in its samples, so checking the four corners bounds every sample.
  for (int corner = 0; corner < 4; ++corner) {
    const Eigen::Vector2f d((corner & 1) ? half : -half, (corner & 2) ? half : -half);
    const Eigen::Vector2f p = px + A_src_dst * d;
    if (!isInsideForInterpolation(img, p.x(), p.y())) return false;
  }
  const Eigen::Vector2f du = A_src_dst.col(0);
  const Eigen::Vector2f dv = A_src_dst.col(1);
  const Eigen::Vector2f start = px - half * du - half * dv;
  warpBilinear(img.data, img.stride, AffineGrid{start.x(), start.y(), du.x(), du.y(), dv.x(), dv.y()}, size, out);
  return true;
}

bool affineWarpPinhole(const CameraModel& cam, const Eigen::Vector2d& px_ref, double depth_ref, const SE3& T_cur_ref,
                       double half_patch_px, Eigen::Matrix2d* A_cur_ref) {
  auto backProject = [&](const Eigen::Vector2d& uv) {
    return Eigen::Vector3d((uv.x() - cam.cx) / cam.fx * depth_ref, (uv.y() - cam.cy) / cam.fy * depth_ref, depth_ref);
  };
  auto projectCur = [&](const Eigen::Vector3d& p_ref, Eigen::Vector2d* uv) {
    const Eigen::Vector3d p = T_cur_ref * p_ref;
    if (p.z() <= 1e-9) return false;
    *uv = Eigen::Vector2d(cam.fx * p.x() / p.z() + cam.cx, cam.fy * p.y() / p.z() + cam.cy);
    return true;
  };
  Eigen::Vector2d c, cu, cv;
  if (!projectCur(backProject(px_ref), &c) ||
      !projectCur(backProject(px_ref + Eigen::Vector2d(half_patch_px, 0.0)), &cu) ||
      !projectCur(backProject(px_ref + Eigen::Vector2d(0.0, half_patch_px)), &cv)) {
    return false;
  }
  A_cur_ref->col(0) = (cu - c) / half_patch_px;
  A_cur_ref->col(1) = (cv - c) / half_patch_px;
  return true;
}

int bestSearchLevel(const Eigen::Matrix2d& A_cur_ref, int max_level) {
  int level = 0;
  double d = A_cur_ref.determinant();
  while (d > 3.0 && level < max_level) {
    ++level;
    d *= 0.25;
  }
  return level;
}

}  // namespace flyvo::vision
