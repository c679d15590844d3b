#include "flyvo/loop/loop_closure.h"

#include "flyvo/loop/loop_params.h"

namespace flyvo::loop {

Status LoopClosureConfig::validate() const { return config::check(*this, "loop_closure."); }

LoopCloser::~LoopCloser() = default;

Result<std::unique_ptr<LoopCloser>> LoopCloser::create(const LoopClosureConfig& config,
                                                       const std::string& vocabulary_path, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  auto voc = reloc::Vocabulary::load(vocabulary_path);
  if (!voc) return Status(voc.status().code(), "loop closure vocabulary " + vocabulary_path + ": " + voc.status().message());
  std::unique_ptr<LoopCloser> c(new LoopCloser());
  c->vocabulary_ = std::make_unique<reloc::Vocabulary>(std::move(*voc));
  auto d = LoopDetector::create(config.detector, *c->vocabulary_, camera);
  if (!d) return Status(d.status().code(), "loop closure: " + d.status().message());
  c->detector_ = std::move(*d);
  c->keyframes_.resize(static_cast<std::size_t>(config.detector.max_keyframes));
  return c;
}

const LoopKeyframe& LoopCloser::keyframe(int i) const {
  const auto cap = static_cast<int>(keyframes_.size());
  return keyframes_[static_cast<std::size_t>((head_ - n_ + i + cap) % cap)];
}

SE3 LoopCloser::correctedPose(int i) const {
  const LoopKeyframe& k = keyframe(i);
  return k.T_world_odom.apply(k.T_odom_c);
}

int LoopCloser::findKeyframe(std::int64_t id) const {
  for (int i = n_ - 1; i >= 0; --i)
    if (keyframe(i).id == id) return i;
  return -1;
}

LoopResult LoopCloser::addKeyframe(std::int64_t keyframe_id, std::int64_t t_ns, const ImageView8& img,
                                   const SE3& T_odom_c, std::span<const Eigen::Vector2f> px,
                                   std::span<const Eigen::Vector3d> p_w) {
  const auto cap = static_cast<int>(keyframes_.size());
  keyframes_[static_cast<std::size_t>(head_)] = LoopKeyframe{keyframe_id, t_ns, T_odom_c, T_world_odom_};
  head_ = (head_ + 1) % cap;
  if (n_ < cap) ++n_;
  LoopResult r = detector_->addKeyframe(keyframe_id, t_ns, img, T_odom_c, px, p_w);
  if (!r.accepted) return r;
  const int m = findKeyframe(r.match_id);
  if (m < 0) return r;
  // The match's odometry world, corrected as it was then, is the reference: the odometry
  // world now maps into it by S_match_query.
  T_world_odom_ = keyframe(m).T_world_odom * r.S_match_query;
  ++corrections_;
  return r;
}

void LoopCloser::clear() {
  detector_->clear();
  n_ = 0;
  head_ = 0;
  T_world_odom_ = Similarity{};
}

}  // namespace flyvo::loop
