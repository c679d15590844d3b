#include "paced_camera.h"

#include <time.h>

#include <algorithm>

#include "flyvo/core/clock.h"

namespace flyvo::app {

namespace {
void sleepNs(std::int64_t ns) {
  if (ns <= 0) return;
  timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  // A signal cuts the sleep short; the caller re-checks the schedule on its next dequeue().
  ::nanosleep(&ts, nullptr);
}
// Frames this far behind schedule count as late (a live camera would have dropped them).
constexpr std::int64_t kLateNs = 2'000'000;
}  // namespace

Status PacedCamera::start() {
  have_origin_ = false;
  have_pending_ = false;
  return inner_.start();
}

hal::DequeueResult PacedCamera::dequeue(std::int64_t timeout_ns, hal::FrameView* frame) {
  if (!have_pending_) {
    const hal::DequeueResult r = inner_.dequeue(timeout_ns, &pending_);
    if (r != hal::DequeueResult::kFrame) return r;
    have_pending_ = true;
  }
  const std::int64_t now = nowNs();
  if (!have_origin_) {
    have_origin_ = true;
    origin_wall_ns_ = now;
    origin_data_ns_ = pending_.meta.t_ns;
  }
  const std::int64_t due =
      origin_wall_ns_ + static_cast<std::int64_t>(static_cast<double>(pending_.meta.t_ns - origin_data_ns_) / speed_);
  if (due - now > timeout_ns) {
    sleepNs(timeout_ns);
    return hal::DequeueResult::kTimeout;
  }
  if (now - due > kLateNs) ++late_;
  sleepNs(due - now);
  have_pending_ = false;
  *frame = pending_;
  frame->meta.t_received_ns = std::max(nowNs(), pending_.meta.t_received_ns);
  return hal::DequeueResult::kFrame;
}

}  // namespace flyvo::app
