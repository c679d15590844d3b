#pragma once
// The loop thread's stage: the mapper hands it every keyframe it indexes (as the relocaliser's
// port, forwarding to the relocaliser), copied into a preallocated slot and passed by index
// through an SPSC ring; the tracker hands it each keyframe's time through another. The loop
// thread runs detection, verification and the pose graph (loop::LoopCloser; Ceres allocates
// there, and only there) and publishes the correction through a sequence lock, which the
// tracker reads with every pose: neither side ever waits for the other.
//
// No free slot (the loop thread is behind) means the keyframe is not searched, and counted.

#include <atomic>
#include <cstdint>
#include <memory>
#include <semaphore>
#include <string>
#include <thread>
#include <vector>

#include "flyvo/core/seqlock.h"
#include "flyvo/core/spsc_ring.h"
#include "flyvo/core/status.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/loop/pose_graph.h"
#include "flyvo/mapping/mapper.h"
#include "flyvo/reloc/map_relocaliser.h"

namespace flyvo::pipeline {

class LoopStage final : public mapping::RelocaliserPort {
 public:
  // Borrows `relocaliser`. `camera` is the tracker's camera (the mapper's images).
  static Result<std::unique_ptr<LoopStage>> create(const loop::LoopClosureConfig& config,
                                                   const std::string& vocabulary_path, const CameraModel& camera,
                                                   reloc::MapRelocaliser* relocaliser, int slots);
  ~LoopStage() override;

  // Mapper thread.
  void addKeyframe(FrameId keyframe_id, const ImageView8& img, const SE3& T_w_c, std::span<const Eigen::Vector2f> px,
                   std::span<const Eigen::Vector3d> p_w) override;
  void clear() override;
  void relocalise(const ImageView8& img, mapping::RelocMsg* out) override;

  // Tracker thread: a keyframe's time (its frame's), and the correction of a pose.
  void keyframeTime(std::uint64_t frame_id, std::int64_t t_ns);
  loop::Correction correction() const { return correction_.load(); }

  // Runs every queued keyframe through the loop closer on the calling thread (the sequential
  // pipeline calls it after each frame); returns how many.
  int drain();
  // The loop thread: drain() until stop(), which drains what is left and joins.
  void start(void (*on_start)(void*), void (*on_exit)(void*), void* user);
  void stop();
  std::thread::native_handle_type nativeHandle() { return thread_.native_handle(); }

  std::uint64_t keyframesDropped() const { return dropped_.load(std::memory_order_relaxed); }
  int loopsAccepted() const { return accepted_.load(std::memory_order_relaxed); }

 private:
  struct Slot {
    std::int64_t id = -1;
    std::uint32_t world = 0;  // clear() starts a new one
    SE3 T_w_c;
    Image8 img;
    std::vector<Eigen::Vector2f> px;
    std::vector<Eigen::Vector3d> p_w;
    std::size_t n = 0;
  };
  struct KeyframeTime {
    std::uint64_t frame_id = 0;
    std::int64_t t_ns = 0;
  };
  LoopStage(reloc::MapRelocaliser* relocaliser, int slots);
  void run(const Slot& s);
  std::int64_t timeOf(std::int64_t id);

  reloc::MapRelocaliser* relocaliser_;
  std::unique_ptr<loop::LoopCloser> closer_;
  std::vector<Slot> slots_;
  DynamicSpscRing<std::int32_t> filled_;  // mapper -> loop
  DynamicSpscRing<std::int32_t> free_;    // loop -> mapper
  DynamicSpscRing<KeyframeTime> times_;   // tracker -> loop
  KeyframeTime pending_time_;
  bool have_pending_time_ = false;
  std::atomic<std::uint32_t> world_{0};  // raised by clear() (mapper thread)
  std::uint32_t loop_world_ = 0;         // the loop closer's (loop thread)
  SeqLock<loop::Correction> correction_;
  std::uint64_t generation_ = 0;
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<int> accepted_{0};
  std::counting_semaphore<> wake_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace flyvo::pipeline
