#include "loop_tap.h"

#include <algorithm>

namespace flyvo::app {

LoopTap::LoopTap(reloc::MapRelocaliser* relocaliser, loop::LoopCloser* closer, int max_points)
    : relocaliser_(relocaliser),
      closer_(closer),
      px_(static_cast<std::size_t>(max_points)),
      p_w_(static_cast<std::size_t>(max_points)) {}

void LoopTap::addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c,
                          std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  relocaliser_->addKeyframe(keyframe_id, img, T_w_c, px, p_w);
  n_ = std::min({px.size(), p_w.size(), px_.size()});
  std::copy_n(px.begin(), n_, px_.begin());
  std::copy_n(p_w.begin(), n_, p_w_.begin());
  id_ = keyframe_id;
  img_ = img;
  T_w_c_ = T_w_c;
  pending_ = true;
}

void LoopTap::clear() {
  relocaliser_->clear();
  closer_->clear();
  pending_ = false;
}

void LoopTap::relocalise(const ImageView8& img, mapping::RelocMsg* out) { relocaliser_->relocalise(img, out); }

bool LoopTap::afterFrame(const frontend::FrameResult& frame, loop::LoopResult* out) {
  if (!pending_) return false;
  pending_ = false;
  // The keyframe is this frame's (a keyframe's job runs within its frame in the replay).
  if (frame.frame_id != static_cast<std::uint64_t>(id_.value)) return false;
  *out = closer_->addKeyframe(id_.value, frame.t_ns, img_, T_w_c_, std::span<const Eigen::Vector2f>(px_.data(), n_),
                              std::span<const Eigen::Vector3d>(p_w_.data(), n_));
  return true;
}

}  // namespace flyvo::app
