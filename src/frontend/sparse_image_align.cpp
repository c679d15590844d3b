#include "flyvo/frontend/sparse_image_align.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Cholesky>

#include "flyvo/vision/interpolate.h"
#include "flyvo/vision/kernels.h"

namespace flyvo::frontend {

Eigen::Matrix<float, 2, 6> projectionJacobian(const Eigen::Matrix<float, 2, 3>& J_pi, const Eigen::Vector3f& p) {
  // J_pi [I, -hat(p)], d(exp(xi) p)/d(xi) at 0, written out: the product through Eigen is a
  // call of its own per patch, and its zero terms add nothing (the sums come out the same).
  Eigen::Matrix<float, 2, 6> J;
  for (int r = 0; r < 2; ++r) {
    J(r, 0) = J_pi(r, 0);
    J(r, 1) = J_pi(r, 1);
    J(r, 2) = J_pi(r, 2);
    J(r, 3) = -J_pi(r, 1) * p.z() + J_pi(r, 2) * p.y();
    J(r, 4) = J_pi(r, 0) * p.z() - J_pi(r, 2) * p.x();
    J(r, 5) = -J_pi(r, 0) * p.y() + J_pi(r, 1) * p.x();
  }
  return J;
}

Eigen::Matrix<float, 2, 6> projectionJacobian(const Eigen::Vector3f& p, float fx, float fy) {
  const float iz = 1.0f / p.z();
  Eigen::Matrix<float, 2, 3> J_pi;
  J_pi << fx * iz, 0.0f, -fx * p.x() * iz * iz, 0.0f, fy * iz, -fy * p.y() * iz * iz;
  return projectionJacobian(J_pi, p);
}

Status SparseImageAlign::configure(const SparseAlignConfig& config, const CameraModel& cam) {
  if (config.min_level < 0 || config.max_level < config.min_level ||
      config.max_level >= vision::ImagePyramid::kMaxLevels) {
    return {Errc::kInvalid, "SparseAlignConfig: need 0 <= min_level (" + std::to_string(config.min_level) +
                                ") <= max_level (" + std::to_string(config.max_level) + ") < " +
                                std::to_string(vision::ImagePyramid::kMaxLevels)};
  }
  if (config.max_points < 1 || config.max_iterations < 1) {
    return {Errc::kInvalid, "SparseAlignConfig: max_points and max_iterations must be >= 1"};
  }
  if (!(cam.fx > 0.0) || !(cam.fy > 0.0)) {
    return {Errc::kInvalid, "SparseImageAlign: camera focal lengths must be positive"};
  }
  config_ = config;
  const vision::CameraF base = vision::CameraF::fromModel(cam);
  for (int l = 0; l < vision::ImagePyramid::kMaxLevels; ++l) cam_[static_cast<std::size_t>(l)] = base.atLevel(l);
  const auto n = static_cast<std::size_t>(config.max_points);
  jac_proj_.resize(n);
  grad_.resize(n * 2 * kPatchArea);
  hessian_.resize(n);
  ref_patch_.resize(n * kPatchArea);
  visible_.resize(n);
  kept_.resize(n);
  residual_.resize(n * kPatchArea);
  patch_rms_.resize(n);
  scratch_.resize(n);
  return Status::ok();
}

void SparseImageAlign::precompute(const ImageView8& ref, std::span<const Eigen::Vector3f> p_ref, int level) {
  const vision::CameraF& cam = cam_[static_cast<std::size_t>(level)];
  const std::size_t n = std::min(p_ref.size(), visible_.size());
  for (std::size_t i = 0; i < n; ++i) {
    visible_[i] = 0;
    const Eigen::Vector3f& p = p_ref[i];
    if (p.z() <= 1e-6f) continue;
    Eigen::Vector2f px;
    Eigen::Matrix<float, 2, 6> J_proj;
    if (!cam.distorted()) {
      if (!cam.project(p, &px)) continue;
      J_proj = projectionJacobian(p, cam.fx, cam.fy);
    } else {
      // The patch is sampled on the raw image, so its Jacobian carries the lens's.
      Eigen::Matrix<float, 2, 3> J_pi;
      if (!cam.projectWithJacobian(p, &px, &J_pi)) continue;
      J_proj = projectionJacobian(J_pi, p);
    }
    // Patch samples at px + (-1.5 .. 1.5), plus one pixel each side for the gradient.
    const float u0 = px.x() - 2.5f;
    const float v0 = px.y() - 2.5f;
    if (!vision::isInsideForInterpolation(ref, u0, v0) ||
        !vision::isInsideForInterpolation(ref, u0 + 5.0f, v0 + 5.0f)) {
      continue;
    }
    const int x0 = static_cast<int>(u0);
    const int y0 = static_cast<int>(v0);
    const float fx = u0 - static_cast<float>(x0);
    const float fy = v0 - static_cast<float>(y0);
    // Rows of 8 where the image has the two extra columns: two whole vector blocks a row are
    // cheaper than one and a scalar tail of 2, and the 6 samples used come out the same.
    float vals[6][8];
    const int w = x0 + 8 < ref.width ? 8 : 6;
    const vision::BilinearWeights bw = vision::BilinearWeights::of(fx, fy);
    if (w == 8) {
      vision::sampleBilinear(ref.data + y0 * ref.stride + x0, ref.stride, bw, 8, 6, &vals[0][0]);
    } else {
      for (int r = 0; r < 6; ++r)
        vision::sampleBilinear(ref.data + (y0 + r) * ref.stride + x0, ref.stride, bw, 6, 1, vals[r]);
    }
    float* patch = &ref_patch_[i * kPatchArea];
    float* gx = &grad_[i * 2 * kPatchArea];
    float* gy = gx + kPatchArea;
    for (int r = 0; r < kPatchSize; ++r) {
      for (int c = 0; c < kPatchSize; ++c) {
        const int k = r * kPatchSize + c;
        patch[k] = vals[r + 1][c + 1];
        gx[k] = 0.5f * (vals[r + 1][c + 2] - vals[r + 1][c]);
        gy[k] = 0.5f * (vals[r + 2][c + 1] - vals[r][c + 1]);
      }
    }
    const Eigen::Map<const Eigen::Matrix<float, kPatchArea, 1>> gx_v(gx), gy_v(gy);
    const float sxx = gx_v.squaredNorm(), sxy = gx_v.dot(gy_v), syy = gy_v.squaredNorm();
    Matrix26f G_J;  // G J_proj
    G_J.row(0) = sxx * J_proj.row(0) + sxy * J_proj.row(1);
    G_J.row(1) = sxy * J_proj.row(0) + syy * J_proj.row(1);
    jac_proj_[i] = J_proj;
    // J_proj^T G_J by hand (Eigen's 6x2 by 2x6 product is an out-of-line loop here).
    Matrix6f& H = hessian_[i];
    for (int c = 0; c < 6; ++c) {
      for (int a = 0; a < 6; ++a) H(a, c) = J_proj(0, a) * G_J(0, c) + J_proj(1, a) * G_J(1, c);
    }
    visible_[i] = 1;
  }
}

namespace {

// Samples the 4x4 patch centred at px into out; false if it leaves the image.
inline bool samplePatch4(const ImageView8& img, const Eigen::Vector2f& px, float* out) {
  const float u0 = px.x() - 1.5f;
  const float v0 = px.y() - 1.5f;
  if (!vision::isInsideForInterpolation(img, u0, v0) || !vision::isInsideForInterpolation(img, u0 + 3.0f, v0 + 3.0f)) {
    return false;
  }
  const int x0 = static_cast<int>(u0);
  const int y0 = static_cast<int>(v0);
  const float fx = u0 - static_cast<float>(x0);
  const float fy = v0 - static_cast<float>(y0);
  vision::sampleBilinear(img.data + y0 * img.stride + x0, img.stride, vision::BilinearWeights::of(fx, fy), 4, 4, out);
  return true;
}

}  // namespace

int SparseImageAlign::evaluate(const ImageView8& cur, std::span<const Eigen::Vector3f> p_ref, int level,
                               const Eigen::Matrix3f& R, const Eigen::Vector3f& t) {
  const vision::CameraF& cam = cam_[static_cast<std::size_t>(level)];
  const std::size_t n = std::min(p_ref.size(), visible_.size());
  int m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!visible_[i]) continue;
    const Eigen::Vector3f pc = R * p_ref[i] + t;
    if (pc.z() <= 1e-6f) continue;
    float sample[kPatchArea];
    Eigen::Vector2f uv;
    if (!cam.project(pc, &uv) || !samplePatch4(cur, uv, sample)) continue;
    const float* ref = &ref_patch_[i * kPatchArea];
    float* res = &residual_[static_cast<std::size_t>(m) * kPatchArea];
    float e2 = 0.0f;
    for (int k = 0; k < kPatchArea; ++k) {
      res[k] = sample[k] - ref[k];
      e2 += res[k] * res[k];
    }
    kept_[static_cast<std::size_t>(m)] = static_cast<int>(i);
    patch_rms_[static_cast<std::size_t>(m)] = std::sqrt(e2 * (1.0f / kPatchArea));
    ++m;
  }
  return m;
}

float SparseImageAlign::medianRms(int m) {
  if (m == 0) return 0.0f;
  std::copy(patch_rms_.begin(), patch_rms_.begin() + m, scratch_.begin());
  auto mid = scratch_.begin() + m / 2;
  std::nth_element(scratch_.begin(), mid, scratch_.begin() + m);
  return *mid;
}

float SparseImageAlign::accumulate(int m, float robust_c, Matrix6f* H, Eigen::Matrix<float, 6, 1>* b, int* n_valid,
                                   float* rms_out) {
  H->setZero();
  b->setZero();
  float cost = 0.0f;
  float sq_sum = 0.0f;
  const float inv_c2 = 1.0f / (robust_c * robust_c);
  const float c2_6 = robust_c * robust_c / 6.0f;
  for (int j = 0; j < m; ++j) {
    const float rms = patch_rms_[static_cast<std::size_t>(j)];
    // Tukey: w = (1 - (e/c)^2)^2 inside c, 0 outside; rho = c^2/6 (1 - (1 - (e/c)^2)^3).
    const float q = rms < robust_c ? 1.0f - (rms * rms) * inv_c2 : 0.0f;
    const float w = q * q;
    cost += c2_6 * (1.0f - q * q * q);
    sq_sum += rms * rms;
    if (w == 0.0f) continue;
    const auto i = static_cast<std::size_t>(kept_[static_cast<std::size_t>(j)]);
    const Eigen::Map<const Eigen::Matrix<float, kPatchArea, 1>> res(
        &residual_[static_cast<std::size_t>(j) * kPatchArea]);
    const Eigen::Map<const Eigen::Matrix<float, kPatchArea, 1>> gx(&grad_[i * 2 * kPatchArea]);
    const Eigen::Map<const Eigen::Matrix<float, kPatchArea, 1>> gy(&grad_[i * 2 * kPatchArea + kPatchArea]);
    const Eigen::Vector2f g_r(gx.dot(res), gy.dot(res));
    H->noalias() += w * hessian_[i];
    b->noalias() += (w * g_r.x()) * jac_proj_[i].row(0).transpose() + (w * g_r.y()) * jac_proj_[i].row(1).transpose();
  }
  *n_valid = m;
  *rms_out = m > 0 ? std::sqrt(sq_sum / static_cast<float>(m)) : 0.0f;
  return m > 0 ? cost / static_cast<float>(m) : std::numeric_limits<float>::infinity();
}

SparseAlignStats SparseImageAlign::align(const vision::ImagePyramid& ref, const vision::ImagePyramid& cur,
                                         std::span<const Eigen::Vector3f> p_ref, SE3* T_cur_ref) {
  SparseAlignStats stats;
  const int top = std::min({config_.max_level, ref.levels() - 1, cur.levels() - 1});
  const int bottom = std::min(config_.min_level, top);
  SE3 T = *T_cur_ref;
  bool finest_converged = false;
  for (int level = top; level >= bottom; --level) {
    precompute(ref.level(level), p_ref, level);
    const ImageView8 cur_img = cur.level(level);
    Eigen::Matrix3f R = T.rotationMatrix().cast<float>();
    Eigen::Vector3f t = T.translation().cast<float>();
    float robust_c = 0.0f;  // from the first iteration's residuals
    float prev_cost = std::numeric_limits<float>::infinity();
    SE3 T_prev = T;
    bool converged = false;
    for (int it = 0; it < config_.max_iterations; ++it) {
      Matrix6f H;
      Eigen::Matrix<float, 6, 1> b;
      int n_valid = 0;
      float rms = 0.0f;
      const int m = evaluate(cur_img, p_ref, level, R, t);
      if (it == 0) robust_c = std::max(config_.min_robust_c, config_.robust_scale * medianRms(m));
      const float cost = accumulate(m, robust_c, &H, &b, &n_valid, &rms);
      ++stats.iterations;
      if (n_valid < 6) break;
      if (cost > prev_cost) {  // the last step made things worse: undo it and stop this level
        T = T_prev;
        converged = true;
        break;
      }
      prev_cost = cost;
      T_prev = T;
      stats.valid_patches = n_valid;
      stats.rms_residual = rms;
      const Eigen::Matrix<double, 6, 1> xi = H.cast<double>().ldlt().solve(b.cast<double>());
      if (!xi.allFinite()) break;
      T = T * SE3::exp(-xi);
      R = T.rotationMatrix().cast<float>();
      t = T.translation().cast<float>();
      if (xi.norm() < static_cast<double>(config_.min_update)) {
        converged = true;
        break;
      }
    }
    if (level == bottom) finest_converged = converged;
  }
  stats.converged = finest_converged;
  *T_cur_ref = T;
  return stats;
}

bool SparseImageAlign::referenceJacobian(const vision::ImagePyramid& ref, std::span<const Eigen::Vector3f> p_ref,
                                         int level, int i, int k, Eigen::Matrix<float, 1, 6>* J) {
  precompute(ref.level(level), p_ref, level);
  if (!visible_[static_cast<std::size_t>(i)]) return false;
  const auto ii = static_cast<std::size_t>(i);
  const float* gx = &grad_[ii * 2 * kPatchArea];
  *J = gx[k] * jac_proj_[ii].row(0) + gx[kPatchArea + k] * jac_proj_[ii].row(1);
  return true;
}

}  // namespace flyvo::frontend
