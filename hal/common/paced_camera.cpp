#include "flyvo/hal/paced_camera.h"

#include <algorithm>
#include <cstdint>

#include "flyvo/core/clock.h"

namespace flyvo::hal {

namespace {
// Frames this far behind schedule count as late (a live camera would have dropped them).
constexpr std::int64_t kLateNs = 2'000'000;
}  // namespace

Status PacedCamera::start() {
  if (have_pending_) inner_.requeue(pending_);
  have_origin_ = false;
  have_pending_ = false;
  return inner_.start();
}

void PacedCamera::stop() {
  if (have_pending_) inner_.requeue(pending_);
  have_pending_ = false;
  inner_.stop();
}

DequeueResult PacedCamera::dequeue(std::int64_t timeout_ns, FrameView* frame) {
  const std::int64_t t_call = nowNs();
  const std::int64_t deadline = timeout_ns < 0 ? INT64_MAX : t_call + timeout_ns;
  if (!have_pending_) {
    const DequeueResult r = inner_.dequeue(timeout_ns, &pending_);
    if (r != DequeueResult::kFrame) return r;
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
  if (due > now && due > deadline) {
    // A signal cuts the sleep short; the frame stays pending for the next call either way.
    sleepUntilNs(deadline);
    return DequeueResult::kTimeout;
  }
  if (now - due > kLateNs) ++late_;
  while (!sleepUntilNs(due)) {
  }
  have_pending_ = false;
  *frame = pending_;
  frame->meta.t_received_ns = std::max(nowNs(), pending_.meta.t_received_ns);
  return DequeueResult::kFrame;
}

}  // namespace flyvo::hal
