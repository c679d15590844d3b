#pragma once
// The counters both live backends (V4L2, Aravis) keep about their stream; each backend's stats
// add its own.

#include <cstdint>

namespace flyvo::hal {

struct LiveStreamStats {
  std::uint64_t frames = 0;
  std::uint64_t dropped = 0;  // from gaps in the device's frame counter
  std::uint64_t timeouts = 0;
  std::uint64_t disconnects = 0;
  std::uint64_t reconnects = 0;
  std::uint64_t reconnect_attempts = 0;
};

}  // namespace flyvo::hal
