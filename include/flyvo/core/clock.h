#pragma once
// The one clock flyvo timestamps with on board: CLOCK_MONOTONIC in int64 nanoseconds. It never
// jumps with NTP or the RTC, and V4L2 buffer timestamps use the same clock, so capture times and
// processing times can be subtracted directly.

#include <cerrno>
#include <cstdint>
#include <ctime>

namespace flyvo {

inline std::int64_t nowNs() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(ts.tv_nsec);
}

// Moves a recent CLOCK_REALTIME stamp onto the monotonic clock using the current offset between
// the two clocks (libraries such as Aravis stamp buffers with the wall clock).
inline std::int64_t realtimeToMonotonicNs(std::int64_t t_realtime_ns) noexcept {
  timespec real{}, mono{};
  ::clock_gettime(CLOCK_REALTIME, &real);
  ::clock_gettime(CLOCK_MONOTONIC, &mono);
  const std::int64_t offset =
      (static_cast<std::int64_t>(real.tv_sec) - static_cast<std::int64_t>(mono.tv_sec)) * 1'000'000'000 +
      (real.tv_nsec - mono.tv_nsec);
  return t_realtime_ns - offset;
}

// Sleeps for duration_ns (nothing when <= 0), resuming after signals.
inline void sleepForNs(std::int64_t duration_ns) noexcept {
  if (duration_ns <= 0) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(duration_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(duration_ns % 1'000'000'000);
  while (::nanosleep(&ts, &ts) != 0 && errno == EINTR) {
  }
}

// Sleeps until nowNs() reaches t_ns. Returns early, with false, when a signal arrives, so that
// a caller waiting on a schedule can look at its stop flag before it waits again.
inline bool sleepUntilNs(std::int64_t t_ns) noexcept {
  if (t_ns <= nowNs()) return true;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  return ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == 0;
}

}  // namespace flyvo
