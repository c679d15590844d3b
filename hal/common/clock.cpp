#include "flyvo/hal/common/clock.h"

#include <algorithm>
#include <cerrno>
#include <ctime>

namespace flyvo::hal {

std::int64_t monotonicNowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::int64_t realtimeToMonotonicNs(std::int64_t t_realtime_ns) {
  timespec real{}, mono{};
  clock_gettime(CLOCK_REALTIME, &real);
  clock_gettime(CLOCK_MONOTONIC, &mono);
  const std::int64_t offset = (static_cast<std::int64_t>(real.tv_sec) - static_cast<std::int64_t>(mono.tv_sec)) * 1'000'000'000 +
                              (real.tv_nsec - mono.tv_nsec);
  return t_realtime_ns - offset;
}

void sleepForNs(std::int64_t duration_ns) {
  if (duration_ns <= 0) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(duration_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(duration_ns % 1'000'000'000);
  while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
  }
}

void Backoff::failed(std::int64_t now_ns) {
  ++attempts_;
  next_ns_ = now_ns + delay_ns_;
  delay_ns_ = std::min(max_ns_, delay_ns_ * 2);
}

}  // namespace flyvo::hal
