#pragma once
// Test camera: frames rendered once into memory, delivered free-running (as fast as they are
// dequeued) in ping-pong order — forward to the last frame, then back — so a short rendered
// flight becomes an arbitrarily long continuous one. Timestamps advance at the nominal rate
// whatever the direction. dequeue() and requeue() allocate nothing. Optionally fails with
// kDisconnected after a given number of frames (a camera that vanishes). To deliver like a live
// camera, wrap it in hal::PacedCamera.

#include <cstdint>
#include <string>
#include <vector>

#include "flyvo/core/clock.h"
#include "flyvo/core/image.h"
#include "flyvo/hal/camera.h"

namespace flyvo::testsupport {

class MemoryCamera final : public hal::Camera {
 public:
  MemoryCamera(const std::vector<Image8>* frames, std::int64_t total_frames, double rate_hz, std::int64_t t0_ns)
      : frames_(frames), total_(total_frames), period_ns_(static_cast<std::int64_t>(1e9 / rate_hz)), t0_ns_(t0_ns) {}

  void failAfter(std::int64_t frames) { fail_after_ = frames; }
  // Index into the rendered frames of the k-th delivered frame.
  static std::size_t pingPong(std::int64_t k, std::size_t n) {
    if (n < 2) return 0;
    const auto period = static_cast<std::int64_t>(2 * (n - 1));
    const std::int64_t m = k % period;
    return static_cast<std::size_t>(m < static_cast<std::int64_t>(n) ? m : period - m);
  }
  std::int64_t timeOf(std::int64_t k) const { return t0_ns_ + k * period_ns_; }

  const char* backendName() const override { return "memory"; }
  hal::ConfigResult configure(hal::StreamConfig& config) override {
    config.width = (*frames_)[0].width();
    config.height = (*frames_)[0].height();
    config.format = hal::PixelFormat::kGray8;
    return {hal::ConfigStatus::kValid, ""};
  }
  Status start() override {
    next_ = 0;
    return Status::ok();
  }
  void stop() override {}
  hal::DequeueResult dequeue(std::int64_t, hal::FrameView* frame) override {
    if (fail_after_ >= 0 && next_ >= fail_after_) {
      error_ = Status(Errc::kDisconnected, "memory camera: unplugged after " + std::to_string(next_) + " frames");
      return hal::DequeueResult::kDisconnected;
    }
    if (next_ >= total_) return hal::DequeueResult::kEndOfStream;
    const Image8& img = (*frames_)[pingPong(next_, frames_->size())];
    frame->gray8 = img.view();
    frame->meta = hal::FrameMeta{};
    frame->meta.t_ns = timeOf(next_);
    frame->meta.t_received_ns = nowNs();
    frame->meta.sequence = static_cast<std::uint64_t>(next_);
    ++next_;
    return hal::DequeueResult::kFrame;
  }
  void requeue(const hal::FrameView&) override {}
  Status lastError() const override { return error_; }

 private:
  const std::vector<Image8>* frames_;
  std::int64_t total_;
  std::int64_t period_ns_;
  std::int64_t t0_ns_;
  std::int64_t next_ = 0;
  std::int64_t fail_after_ = -1;
  Status error_;
};

}  // namespace flyvo::testsupport
