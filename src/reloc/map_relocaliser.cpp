#include "flyvo/reloc/map_relocaliser.h"

#include <algorithm>

#include <Eigen/Geometry>

namespace flyvo::reloc {

Result<std::unique_ptr<MapRelocaliser>> MapRelocaliser::create(const RelocaliserConfig& config,
                                                               const std::string& vocabulary_path,
                                                               const CameraModel& camera) {
  auto voc = Vocabulary::load(vocabulary_path);
  if (!voc)
    return Status(voc.status().code(), "relocaliser vocabulary " + vocabulary_path + ": " + voc.status().message());
  std::unique_ptr<MapRelocaliser> m(new MapRelocaliser());
  m->vocabulary_ = std::make_unique<Vocabulary>(std::move(*voc));
  auto r = Relocaliser::create(config, *m->vocabulary_, camera);
  if (!r) return Status(r.status().code(), "relocaliser: " + r.status().message());
  m->reloc_ = std::move(*r);
  return m;
}

void MapRelocaliser::addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c,
                                 std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  if (reloc_->addKeyframe(keyframe_id.value, img, T_w_c, px, p_w)) {
    ++stats_.keyframes_added;
  } else {
    ++stats_.keyframes_refused;  // e.g. too few points to describe: the keyframe is not indexed
  }
}

void MapRelocaliser::clear() { reloc_->clear(); }

void MapRelocaliser::relocalise(const ImageView8& img, mapping::RelocMsg* out) {
  ++stats_.queries;
  last_ = reloc_->relocalise(img);
  out->success = last_.success;
  out->keyframe_id = FrameId(last_.keyframe_id);
  out->inliers = last_.inliers;
  out->n_points = 0;
  if (!last_.success) return;
  ++stats_.successes;
  const Eigen::Quaterniond q = last_.T_w_c.unitQuaternion();
  out->q_w_c[0] = q.w();
  out->q_w_c[1] = q.x();
  out->q_w_c[2] = q.y();
  out->q_w_c[3] = q.z();
  for (int i = 0; i < 3; ++i) out->p_w_c[i] = last_.T_w_c.translation()[i];
  const auto px = reloc_->inlierPixels();
  const auto pw = reloc_->inlierPoints();
  const std::size_t n = std::min({px.size(), pw.size(), static_cast<std::size_t>(mapping::kMaxRelocPoints)});
  for (std::size_t i = 0; i < n; ++i) {
    out->px[i][0] = static_cast<float>(px[i].x());
    out->px[i][1] = static_cast<float>(px[i].y());
    for (int j = 0; j < 3; ++j) out->p_w[i][j] = pw[i][j];
  }
  out->n_points = static_cast<std::int32_t>(n);
}

}  // namespace flyvo::reloc
