#include "flyvo/core/perf.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

namespace flyvo {

std::size_t PerfCounter::bucketOf(std::uint64_t v) noexcept {
  if (v < 2 * kSubBuckets) return static_cast<std::size_t>(v);
  const int msb = std::bit_width(v) - 1;
  if (msb >= kMaxBits) return kBucketCount - 1;
  const int shift = msb - kSubBucketBits;
  const std::uint64_t mantissa = v >> shift;  // in [kSubBuckets, 2 * kSubBuckets)
  return static_cast<std::size_t>(shift) * kSubBuckets + static_cast<std::size_t>(mantissa);
}

std::uint64_t PerfCounter::bucketLow(std::size_t bucket) noexcept {
  if (bucket < 2 * kSubBuckets) return bucket;
  const std::size_t shift = bucket / kSubBuckets - 1;
  const std::uint64_t mantissa = bucket % kSubBuckets + kSubBuckets;
  return mantissa << shift;
}

std::uint64_t PerfCounter::bucketWidth(std::size_t bucket) noexcept {
  if (bucket < 2 * kSubBuckets) return 1;
  return std::uint64_t{1} << (bucket / kSubBuckets - 1);
}

std::int64_t PerfCounter::percentileFrom(const std::array<std::uint64_t, kBucketCount>& snap, std::uint64_t total,
                                         double p, std::uint64_t lo, std::uint64_t hi) const noexcept {
  if (total == 0) return 0;
  p = std::clamp(p, 0.0, 100.0);
  auto rank = static_cast<std::uint64_t>(std::ceil(p / 100.0 * static_cast<double>(total)));
  rank = std::clamp<std::uint64_t>(rank, 1, total);
  std::uint64_t seen = 0;
  for (std::size_t b = 0; b < kBucketCount; ++b) {
    seen += snap[b];
    if (seen >= rank) {
      const std::uint64_t mid = bucketLow(b) + (bucketWidth(b) - 1) / 2;
      return static_cast<std::int64_t>(std::clamp(mid, lo, hi));
    }
  }
  return static_cast<std::int64_t>(hi);
}

PerfStats PerfCounter::stats() const noexcept {
  // Percentiles are ranked against the bucket total of the same snapshot, not count_, so a
  // sample recorded half-way through this read cannot push the rank past the last bucket.
  std::array<std::uint64_t, kBucketCount> snap;
  std::uint64_t total = 0;
  for (std::size_t b = 0; b < kBucketCount; ++b) {
    snap[b] = buckets_[b].load(std::memory_order_relaxed);
    total += snap[b];
  }
  PerfStats s;
  s.count = count_.load(std::memory_order_relaxed);
  if (s.count == 0 || total == 0) return s;
  const std::uint64_t lo = min_ns_.load(std::memory_order_relaxed);
  const std::uint64_t hi = max_ns_.load(std::memory_order_relaxed);
  s.mean_ns = static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / static_cast<double>(s.count);
  s.min_ns = static_cast<std::int64_t>(lo);
  s.max_ns = static_cast<std::int64_t>(hi);
  s.p50_ns = percentileFrom(snap, total, 50.0, lo, hi);
  s.p99_ns = percentileFrom(snap, total, 99.0, lo, hi);
  return s;
}

std::int64_t PerfCounter::percentileNs(double p) const noexcept {
  std::array<std::uint64_t, kBucketCount> snap;
  std::uint64_t total = 0;
  for (std::size_t b = 0; b < kBucketCount; ++b) {
    snap[b] = buckets_[b].load(std::memory_order_relaxed);
    total += snap[b];
  }
  return percentileFrom(snap, total, p, min_ns_.load(std::memory_order_relaxed),
                        max_ns_.load(std::memory_order_relaxed));
}

void PerfCounter::reset() noexcept {
  count_.store(0, std::memory_order_relaxed);
  sum_ns_.store(0, std::memory_order_relaxed);
  max_ns_.store(0, std::memory_order_relaxed);
  min_ns_.store(UINT64_MAX, std::memory_order_relaxed);
  for (auto& b : buckets_) b.store(0, std::memory_order_relaxed);
}

PerfRegistry::PerfRegistry(std::size_t max_counters)
    : max_counters_(max_counters), counters_(std::make_unique<PerfCounter[]>(max_counters)) {}

Result<PerfCounter*> PerfRegistry::add(std::string_view name) {
  if (name.empty()) return Status(Errc::kInvalid, "perf counter: empty name");
  if (name.find_first_of(",\n\"") != std::string_view::npos) {
    return Status(Errc::kInvalid,
                  "perf counter '" + std::string(name) + "': name may not contain ',', '\"' or a newline");
  }
  if (frozen_) {
    return Status(Errc::kInvalid,
                  "perf counter '" + std::string(name) + "': registry is frozen (add counters at start-up)");
  }
  if (find(name) != nullptr) {
    return Status(Errc::kInvalid, "perf counter '" + std::string(name) + "': already registered");
  }
  if (size_ >= max_counters_) {
    return Status(Errc::kFull, "perf counter '" + std::string(name) + "': registry full (" +
                                   std::to_string(max_counters_) + " counters)");
  }
  PerfCounter& c = counters_[size_++];
  c.name_ = std::string(name);
  return &c;
}

PerfCounter* PerfRegistry::find(std::string_view name) noexcept {
  for (std::size_t i = 0; i < size_; ++i) {
    if (counters_[i].name_ == name) return &counters_[i];
  }
  return nullptr;
}

std::string PerfRegistry::summaryTable() const {
  std::size_t width = 7;
  for (std::size_t i = 0; i < size_; ++i) width = std::max(width, counters_[i].name_.size());
  const int w = static_cast<int>(width);
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-*s %10s %10s %10s %10s %10s\n", w, "counter", "count", "mean_us", "p50_us",
                "p99_us", "max_us");
  out += line;
  for (std::size_t i = 0; i < size_; ++i) {
    const PerfStats s = counters_[i].stats();
    std::snprintf(line, sizeof line, "%-*s %10llu %10.1f %10.1f %10.1f %10.1f\n", w, counters_[i].name_.c_str(),
                  static_cast<unsigned long long>(s.count), s.mean_ns * 1e-3, static_cast<double>(s.p50_ns) * 1e-3,
                  static_cast<double>(s.p99_ns) * 1e-3, static_cast<double>(s.max_ns) * 1e-3);
    out += line;
  }
  return out;
}

void PerfRegistry::printSummary(std::FILE* out) const {
  const std::string table = summaryTable();
  std::fwrite(table.data(), 1, table.size(), out);
}

std::string PerfRegistry::csv() const {
  std::string out = "name,count,mean_ns,min_ns,p50_ns,p99_ns,max_ns\n";
  char line[96];
  for (std::size_t i = 0; i < size_; ++i) {
    const PerfStats s = counters_[i].stats();
    std::snprintf(line, sizeof line, ",%llu,%.1f,%lld,%lld,%lld,%lld\n", static_cast<unsigned long long>(s.count),
                  s.mean_ns, static_cast<long long>(s.min_ns), static_cast<long long>(s.p50_ns),
                  static_cast<long long>(s.p99_ns), static_cast<long long>(s.max_ns));
    out += counters_[i].name_;
    out += line;
  }
  return out;
}

Status PerfRegistry::writeCsv(const std::string& path) const {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  if (!file) {
    return Status(Errc::kIo, path + ": cannot open for writing: " + std::strerror(errno));
  }
  const std::string text = csv();
  file.write(text.data(), static_cast<std::streamsize>(text.size()));
  file.close();
  if (!file) return Status(Errc::kIo, path + ": write failed");
  return Status::ok();
}

}  // namespace flyvo
