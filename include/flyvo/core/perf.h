#pragma once
// Always-on perf counters in the PX4 style: count, mean, p50, p99 and max of a duration in ns.
//
// record() costs a few relaxed atomic loads/stores and no allocation, so counters stay on in
// flight builds; a ScopedPerf adds one clock read pair (nowNs(), CLOCK_MONOTONIC).
//
// Percentiles come from a fixed log-linear histogram: durations below 64 ns have a bucket each,
// and every power-of-two range above that is split into 32 equal buckets. A percentile is
// reported as the midpoint of the bucket holding the exact (nearest-rank) sample, clamped to the
// observed min and max, so it is within 1/64 (1.6 %) of the exact value, and exact below 64 ns.
// count, mean, min and max are exact. Durations up to 2^42 ns (73 min) are binned; longer ones
// land in the last bucket (max stays exact).
//
// Threading: each counter has one writer thread. Any thread may read stats() at any time; a
// read concurrent with a write may miss that sample, never returns torn values.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <string_view>

#include "flyvo/core/clock.h"
#include "flyvo/core/status.h"

namespace flyvo {

struct PerfStats {
  std::uint64_t count = 0;
  double mean_ns = 0.0;
  std::int64_t min_ns = 0;
  std::int64_t p50_ns = 0;
  std::int64_t p99_ns = 0;
  std::int64_t max_ns = 0;
};

class PerfCounter {
 public:
  static constexpr int kSubBucketBits = 5;
  static constexpr int kSubBuckets = 1 << kSubBucketBits;  // per power of two
  static constexpr int kMaxBits = 42;                      // binned range: [0, 2^42) ns
  static constexpr std::size_t kBucketCount = static_cast<std::size_t>(kMaxBits - kSubBucketBits + 1) * kSubBuckets;

  PerfCounter() = default;
  PerfCounter(const PerfCounter&) = delete;
  PerfCounter& operator=(const PerfCounter&) = delete;

  // Writer thread only. Negative durations (a clock misuse) count as 0.
  void record(std::int64_t duration_ns) noexcept {
    const std::uint64_t v = duration_ns > 0 ? static_cast<std::uint64_t>(duration_ns) : 0;
    bump(buckets_[bucketOf(v)], 1);
    bump(count_, 1);
    bump(sum_ns_, v);
    if (v > max_ns_.load(std::memory_order_relaxed)) max_ns_.store(v, std::memory_order_relaxed);
    if (v < min_ns_.load(std::memory_order_relaxed)) min_ns_.store(v, std::memory_order_relaxed);
  }

  // Any thread. Percentiles are nearest-rank, 0 < p <= 100 (clamped).
  PerfStats stats() const noexcept;
  std::int64_t percentileNs(double p) const noexcept;
  std::uint64_t count() const noexcept { return count_.load(std::memory_order_relaxed); }

  // Not safe while the writer records; for use between runs.
  void reset() noexcept;

  const std::string& name() const noexcept { return name_; }

  // Histogram geometry, public so tests can check the stated accuracy.
  static std::size_t bucketOf(std::uint64_t v) noexcept;
  static std::uint64_t bucketLow(std::size_t bucket) noexcept;
  static std::uint64_t bucketWidth(std::size_t bucket) noexcept;

 private:
  friend class PerfRegistry;

  // Single writer: load + store, not a locked read-modify-write.
  static void bump(std::atomic<std::uint64_t>& a, std::uint64_t by) noexcept {
    a.store(a.load(std::memory_order_relaxed) + by, std::memory_order_relaxed);
  }
  std::int64_t percentileFrom(const std::array<std::uint64_t, kBucketCount>& snap, std::uint64_t total, double p,
                              std::uint64_t lo, std::uint64_t hi) const noexcept;

  std::string name_;
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::uint64_t> sum_ns_{0};
  std::atomic<std::uint64_t> max_ns_{0};
  std::atomic<std::uint64_t> min_ns_{UINT64_MAX};
  std::array<std::atomic<std::uint64_t>, kBucketCount> buckets_{};
};

// Times the enclosing scope into a counter.
class ScopedPerf {
 public:
  explicit ScopedPerf(PerfCounter& counter) noexcept : counter_(counter), start_ns_(nowNs()) {}
  ~ScopedPerf() { counter_.record(nowNs() - start_ns_); }
  ScopedPerf(const ScopedPerf&) = delete;
  ScopedPerf& operator=(const ScopedPerf&) = delete;

 private:
  PerfCounter& counter_;
  std::int64_t start_ns_;
};

// Named counters, all created at start-up: the registry's storage is allocated in its
// constructor, add() is refused once freeze() has been called, and counter addresses never
// change, so stages keep a PerfCounter& for their lifetime.
class PerfRegistry {
 public:
  explicit PerfRegistry(std::size_t max_counters);
  PerfRegistry(const PerfRegistry&) = delete;
  PerfRegistry& operator=(const PerfRegistry&) = delete;

  // Errors: empty or duplicate name, registry full, registry frozen.
  Result<PerfCounter*> add(std::string_view name);
  void freeze() noexcept { frozen_ = true; }
  bool frozen() const noexcept { return frozen_; }

  PerfCounter* find(std::string_view name) noexcept;
  std::size_t size() const noexcept { return size_; }
  std::size_t maxCounters() const noexcept { return max_counters_; }
  const PerfCounter& at(std::size_t i) const noexcept { return counters_[i]; }

  // Human-readable table in microseconds: name, count, mean, p50, p99, max. Allocates; call it
  // from a reporting thread or at exit, not from a stage.
  std::string summaryTable() const;
  void printSummary(std::FILE* out) const;
  // One row per counter, in ns: name,count,mean_ns,min_ns,p50_ns,p99_ns,max_ns.
  std::string csv() const;
  Status writeCsv(const std::string& path) const;

 private:
  std::size_t max_counters_;
  std::unique_ptr<PerfCounter[]> counters_;
  std::size_t size_ = 0;
  bool frozen_ = false;
};

}  // namespace flyvo
