#include "aravis_reconnect.h"

#include <algorithm>

#include "flyvo/core/clock.h"
#include "flyvo/hal/backoff.h"

namespace flyvo::hal {

void ReconnectWorker::start(Attempt attempt, std::int64_t initial_ns, std::int64_t max_ns) {
  attempt_ = std::move(attempt);
  cancel_.store(false);
  ok_.store(false);
  running_.store(true);
  thread_ = std::thread(&ReconnectWorker::loop, this, initial_ns, max_ns);
}

void ReconnectWorker::loop(std::int64_t initial_ns, std::int64_t max_ns) {
  Backoff backoff(initial_ns, max_ns);
  backoff.failed(nowNs());
  while (!cancel_.load(std::memory_order_acquire)) {
    const std::int64_t now = nowNs();
    if (!backoff.due(now)) {
      sleepForNs(std::min<std::int64_t>(10'000'000, backoff.nextAttemptNs() - now));
      continue;
    }
    attempts_.fetch_add(1, std::memory_order_relaxed);
    if (attempt_(&why_)) {
      ok_.store(true, std::memory_order_release);
      break;
    }
    backoff.failed(nowNs());
  }
  running_.store(false, std::memory_order_release);
}

void ReconnectWorker::waitUntil(std::int64_t deadline_ns) const {
  for (std::int64_t now = nowNs(); running() && now < deadline_ns; now = nowNs()) {
    sleepForNs(std::min<std::int64_t>(5'000'000, deadline_ns - now));
  }
}

bool ReconnectWorker::join() {
  thread_.join();
  return ok_.load();
}

bool ReconnectWorker::cancel() {
  if (!thread_.joinable()) return false;
  cancel_.store(true, std::memory_order_release);
  return join();
}

}  // namespace flyvo::hal
