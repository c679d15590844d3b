#include "flyvo/hal/backoff.h"

#include <algorithm>

namespace flyvo::hal {

void Backoff::failed(std::int64_t now_ns) {
  ++attempts_;
  next_ns_ = now_ns + delay_ns_;
  delay_ns_ = std::min(max_ns_, delay_ns_ * 2);
}

}  // namespace flyvo::hal
