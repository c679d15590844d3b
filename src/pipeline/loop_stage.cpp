#include "loop_stage.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

namespace flyvo::pipeline {

LoopStage::LoopStage(reloc::MapRelocaliser* relocaliser, int slots)
    : relocaliser_(relocaliser),
      slots_(static_cast<std::size_t>(slots)),
      filled_(static_cast<std::size_t>(slots)),
      free_(static_cast<std::size_t>(slots)),
      times_(static_cast<std::size_t>(4 * slots)) {}

LoopStage::~LoopStage() { stop(); }

Result<std::unique_ptr<LoopStage>> LoopStage::create(const loop::LoopClosureConfig& config,
                                                     const std::string& vocabulary_path, const CameraModel& camera,
                                                     reloc::MapRelocaliser* relocaliser, int slots) {
  auto closer = loop::LoopCloser::create(config, vocabulary_path, camera);
  if (!closer) return closer.status();
  std::unique_ptr<LoopStage> st(new LoopStage(relocaliser, slots));
  st->closer_ = std::move(*closer);
  const auto points = static_cast<std::size_t>(config.detector.max_points_per_keyframe);
  for (std::size_t i = 0; i < st->slots_.size(); ++i) {
    Slot& s = st->slots_[i];
    s.img = Image8(camera.width, camera.height);
    s.px.assign(points, Eigen::Vector2f::Zero());  // resident from the start
    s.p_w.assign(points, Eigen::Vector3d::Zero());
    (void)st->free_.try_push(static_cast<std::int32_t>(i));
  }
  return st;
}

void LoopStage::addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c,
                            std::span<const Eigen::Vector2f> px, std::span<const Eigen::Vector3d> p_w) {
  relocaliser_->addKeyframe(keyframe_id, img, T_w_c, px, p_w);
  std::int32_t i = -1;
  if (!free_.try_pop(i)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  Slot& s = slots_[static_cast<std::size_t>(i)];
  s.id = keyframe_id.value;
  s.world = world_.load(std::memory_order_relaxed);
  s.T_w_c = T_w_c;
  const int w = std::min(img.width, s.img.width()), h = std::min(img.height, s.img.height());
  for (int y = 0; y < h; ++y) std::copy_n(img.row(y), w, s.img.view().row(y));
  s.n = std::min({px.size(), p_w.size(), s.px.size()});
  std::copy_n(px.begin(), s.n, s.px.begin());
  std::copy_n(p_w.begin(), s.n, s.p_w.begin());
  (void)filled_.try_push(i);  // never full: it holds at most every slot
  wake_.release();
}

void LoopStage::clear() {
  relocaliser_->clear();
  world_.fetch_add(1, std::memory_order_relaxed);
}

void LoopStage::relocalise(const ImageView8& img, mapping::RelocMsg* out) { relocaliser_->relocalise(img, out); }

void LoopStage::keyframeTime(std::uint64_t frame_id, std::int64_t t_ns) {
  (void)times_.try_push(KeyframeTime{frame_id, t_ns});  // full: the keyframe's time is estimated
}

// The tracker sends the time of every keyframe in order; the mapper's keyframes are a subset
// in the same order, and the tracker sends before the mapper can finish the job.
std::int64_t LoopStage::timeOf(std::int64_t id) {
  for (;;) {
    if (!have_pending_time_ && !times_.try_pop(pending_time_)) return -1;
    have_pending_time_ = true;
    if (static_cast<std::int64_t>(pending_time_.frame_id) > id) return -1;
    have_pending_time_ = false;
    if (static_cast<std::int64_t>(pending_time_.frame_id) == id) return pending_time_.t_ns;
  }
}

void LoopStage::run(const Slot& s) {
  if (s.world != loop_world_) {
    // A new odometry world: the old keyframes cannot close loops and the correction is void.
    closer_->clear();
    loop_world_ = s.world;
    correction_.store(loop::Correction::from(Sim3(), FrameId(s.id), 0, ++generation_));
  }
  // The tracker sends the keyframe's time as soon as its frame is done; the mapper may be
  // quicker.
  std::int64_t t_ns = timeOf(s.id);
  for (int tries = 0; t_ns < 0 && tries < 100; ++tries) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    t_ns = timeOf(s.id);
  }
  const loop::LoopResult r = closer_->addKeyframe(s.id, t_ns, std::as_const(s.img).view(), s.T_w_c,
                                                  std::span<const Eigen::Vector2f>(s.px.data(), s.n),
                                                  std::span<const Eigen::Vector3d>(s.p_w.data(), s.n));
  if (!r.accepted) return;
  accepted_.fetch_add(1, std::memory_order_relaxed);
  const Sim3& S = closer_->T_world_odom();
  correction_.store(loop::Correction::from(S, FrameId(s.id), t_ns, ++generation_));
  std::fprintf(stderr,
               "flyvo: loop: keyframe %lld -> %lld (%d inliers, rms %.2f px); correction %llu: scale %.4f, "
               "t %.3f %.3f %.3f, pose graph %d keyframes, %d loops\n",
               static_cast<long long>(r.query_id), static_cast<long long>(r.match_id), r.inliers, r.rms_px,
               static_cast<unsigned long long>(generation_), S.scale(), S.translation().x(), S.translation().y(),
               S.translation().z(), closer_->graph().size(), closer_->graph().loopCount());
}

int LoopStage::drain() {
  int n = 0;
  std::int32_t i = -1;
  while (filled_.try_pop(i)) {
    run(slots_[static_cast<std::size_t>(i)]);
    (void)free_.try_push(i);
    ++n;
  }
  return n;
}

void LoopStage::start(void (*on_start)(void*), void (*on_exit)(void*), void* user) {
  thread_ = std::thread([this, on_start, on_exit, user] {
    if (on_start != nullptr) on_start(user);
    closer_->warmUp();
    while (!stop_.load(std::memory_order_acquire)) {
      if (drain() == 0) (void)wake_.try_acquire_for(std::chrono::milliseconds(50));
    }
    (void)drain();
    if (on_exit != nullptr) on_exit(user);
  });
}

void LoopStage::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_release);
  wake_.release();
  thread_.join();
}

}  // namespace flyvo::pipeline
