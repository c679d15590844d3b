#pragma once
// The one clock flyvo timestamps with on board: CLOCK_MONOTONIC in int64 nanoseconds. It never
// jumps with NTP or the RTC, and V4L2 buffer timestamps use the same clock, so capture times and
// processing times can be subtracted directly.

#include <cstdint>
#include <ctime>

namespace flyvo {

inline std::int64_t nowNs() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(ts.tv_nsec);
}

}  // namespace flyvo
