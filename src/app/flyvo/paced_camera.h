#pragma once
// Delivers another backend's frames on the schedule of their timestamps, for sources that
// produce frames as fast as they are asked (the synthetic renderer): the first frame goes out
// at once, frame k at t0 + (t_k - t_0) / speed on the monotonic clock, as a live camera would.
// A frame rendered late goes out at once and is counted. t_received_ns is the delivery time.
//
// Not thread-safe, like every backend: one thread drives it.

#include <cstdint>

#include "flyvo/hal/camera.h"

namespace flyvo::app {

class PacedCamera final : public hal::Camera {
 public:
  // Borrows `inner` for its lifetime.
  PacedCamera(hal::Camera& inner, double speed) : inner_(inner), speed_(speed > 0.0 ? speed : 1.0) {}

  const char* backendName() const override { return inner_.backendName(); }
  hal::ConfigResult configure(hal::StreamConfig& config) override { return inner_.configure(config); }
  Status start() override;
  void stop() override { inner_.stop(); }
  hal::DequeueResult dequeue(std::int64_t timeout_ns, hal::FrameView* frame) override;
  void requeue(const hal::FrameView& frame) override { inner_.requeue(frame); }
  Status lastError() const override { return inner_.lastError(); }

  std::uint64_t lateFrames() const noexcept { return late_; }

 private:
  hal::Camera& inner_;
  double speed_;
  bool have_origin_ = false;
  std::int64_t origin_wall_ns_ = 0;
  std::int64_t origin_data_ns_ = 0;
  bool have_pending_ = false;
  hal::FrameView pending_;
  std::uint64_t late_ = 0;
};

}  // namespace flyvo::app
