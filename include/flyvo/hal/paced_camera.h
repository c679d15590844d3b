#pragma once
// The one pacer: delivers another backend's frames on the schedule of their timestamps, for
// sources that produce frames as fast as they are asked (dataset replay, the synthetic
// renderer). The first frame goes out at once, frame k at t0 + (t_k - t_0) / speed on the
// monotonic clock, as a live camera would deliver them. A frame that is ready late goes out at
// once and is counted. t_received_ns is the delivery time.
//
// A frame taken from the inner camera but not due yet is held here until it is due; stop()
// hands it back. Not thread-safe, like every backend: one thread drives it.

#include <cstdint>

#include "flyvo/hal/camera.h"

namespace flyvo::hal {

class PacedCamera final : public Camera {
 public:
  // Borrows `inner` for its lifetime. speed: 2 delivers twice as fast as recorded.
  PacedCamera(Camera& inner, double speed) : inner_(inner), speed_(speed > 0.0 ? speed : 1.0) {}

  const char* backendName() const override { return inner_.backendName(); }
  ConfigResult configure(StreamConfig& config) override { return inner_.configure(config); }
  // Restarts the schedule: the next frame is delivered at once.
  Status start() override;
  void stop() override;
  // Waits for the next frame until it is due; timeout_ns < 0 waits as long as it takes.
  DequeueResult dequeue(std::int64_t timeout_ns, FrameView* frame) override;
  void requeue(const FrameView& frame) override { inner_.requeue(frame); }
  Status lastError() const override { return inner_.lastError(); }
  std::uint64_t skippedFrames() const override { return inner_.skippedFrames(); }

  // Frames delivered more than a couple of milliseconds behind schedule.
  std::uint64_t lateFrames() const noexcept { return late_; }

 private:
  Camera& inner_;
  double speed_;
  bool have_origin_ = false;
  std::int64_t origin_wall_ns_ = 0;
  std::int64_t origin_data_ns_ = 0;
  bool have_pending_ = false;
  FrameView pending_;
  std::uint64_t late_ = 0;
};

}  // namespace flyvo::hal
