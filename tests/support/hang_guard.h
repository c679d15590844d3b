#pragma once
// Wall-clock limits in the tests only stop a hung test from hanging CI; none is a speed check
// (speed is measured in the benchmarks). Under qemu-user (FLYVO_UNDER_EMULATION) the same work
// takes 5-50x longer, more on a loaded machine, and under the sanitizers (FLYVO_SANITIZED; TSan's
// terrain generation at start-up alone takes minutes on a loaded 2-core machine) several times
// longer, so every such limit goes through hangGuard().

#include <chrono>
#include <cstdint>

namespace flyvo::testsupport {

#if defined(FLYVO_UNDER_EMULATION) || defined(FLYVO_SANITIZED)
inline constexpr int kHangGuardScale = 10;
#else
inline constexpr int kHangGuardScale = 1;
#endif

template <class Rep, class Period>
constexpr std::chrono::duration<Rep, Period> hangGuard(std::chrono::duration<Rep, Period> limit) {
  return limit * kHangGuardScale;
}

// hangGuard for the nanosecond timeouts of the camera API.
constexpr std::int64_t hangGuardNs(std::int64_t limit_ns) { return limit_ns * kHangGuardScale; }

}  // namespace flyvo::testsupport
