#include "photometric_refiner.h"

#include <cmath>

#include "flyvo/vision/camera_f.h"
#include "flyvo/vision/feature_align.h"
#include "flyvo/vision/patch.h"

namespace flyvo::reloc {

int alignMatches(const RelocaliserConfig& config, const CameraModel& camera, const KeyframeStore& store,
                 const ImageView8& img, const Correspondences& in, int m, const SE3& T_c_w, Correspondences* out) {
  // The feature alignment's patch and photometric limits (the front end's ReprojectorConfig).
  constexpr int kPatch = 8;
  constexpr float kMaxAlignRms = 40.0f;
  constexpr float kMinGain = 0.5f, kMaxGain = 2.0f;
  const double gate2 = config.ransac_px * config.ransac_px;
  const double move2 = config.refine_max_move_px * config.refine_max_move_px;
  const vision::Align2DConfig align;
  int n = 0;
  for (int i = 0; i < m; ++i) {
    const auto fi = static_cast<std::size_t>(i);
    const Eigen::Vector3d p_c = T_c_w * in.object[fi];
    Eigen::Vector2d uv;
    if (!camera.project(p_c, &uv) || (uv - in.uv[fi]).squaredNorm() > gate2) continue;
    const auto entry = static_cast<std::size_t>(in.entry[fi]);
    ImageView8 stored;
    Eigen::Vector2f at;
    if (!store.patch(entry, &stored, &at)) continue;
    const SE3& T_w_ref = store.slotOfEntry(entry).T_w_c;
    Eigen::Matrix2d A_cur_ref;
    if (!vision::affineWarpCamera(camera, T_w_ref.inverse() * in.object[fi], T_c_w * T_w_ref, &A_cur_ref) ||
        !(std::abs(A_cur_ref.determinant()) > 1e-3))
      continue;
    float ref[(kPatch + 2) * (kPatch + 2)];
    if (!vision::warpAffinePatch(stored, A_cur_ref.inverse().cast<float>(), at, kPatch + 2, ref)) continue;
    Eigen::Vector2f px = uv.cast<float>();
    const vision::Align2DResult r = vision::align2D(img, ref, kPatch, align, &px);
    if (!r.converged || r.rms > kMaxAlignRms || r.gain < kMinGain || r.gain > kMaxGain) continue;
    const Eigen::Vector2d px_d = px.cast<double>();
    if ((px_d - uv).squaredNorm() > move2) continue;
    const auto k = static_cast<std::size_t>(n++);
    out->object[k] = in.object[fi];
    out->uv[k] = px_d;
  }
  return n;
}

}  // namespace flyvo::reloc
