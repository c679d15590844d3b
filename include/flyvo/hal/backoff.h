#pragma once
// The reconnect back-off both live backends (V4L2, Aravis) use. Times are flyvo::nowNs().

#include <cstdint>

namespace flyvo::hal {

// Exponential back-off between reconnect attempts: initial, doubling, capped at max.
class Backoff {
 public:
  Backoff(std::int64_t initial_ns, std::int64_t max_ns) : initial_ns_(initial_ns), max_ns_(max_ns) {}

  void reset() {
    delay_ns_ = initial_ns_;
    next_ns_ = 0;
    attempts_ = 0;
  }
  // May an attempt be made at now_ns?
  bool due(std::int64_t now_ns) const { return now_ns >= next_ns_; }
  std::int64_t nextAttemptNs() const { return next_ns_; }
  // Records a failed attempt made at now_ns and schedules the next one.
  void failed(std::int64_t now_ns);
  int attempts() const { return attempts_; }
  std::int64_t currentDelayNs() const { return delay_ns_; }

 private:
  std::int64_t initial_ns_;
  std::int64_t max_ns_;
  std::int64_t delay_ns_ = initial_ns_;
  std::int64_t next_ns_ = 0;
  int attempts_ = 0;
};

}  // namespace flyvo::hal
