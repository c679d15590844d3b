#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/core/perf.h"

namespace flyvo {
namespace {

// The nearest-rank percentile the histogram is specified against.
std::int64_t exactPercentile(std::vector<std::int64_t> v, double p) {
  std::sort(v.begin(), v.end());
  auto rank = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
  rank = std::clamp<std::size_t>(rank, 1, v.size());
  return v[rank - 1];
}

void expectWithinStatedAccuracy(const std::vector<std::int64_t>& samples, const char* what) {
  PerfCounter c;
  for (std::int64_t s : samples) c.record(s);
  for (double p : {1.0, 10.0, 50.0, 90.0, 99.0, 99.9, 100.0}) {
    const std::int64_t exact = exactPercentile(samples, p);
    const std::int64_t got = c.percentileNs(p);
    // Stated in perf.h: exact below 64 ns, within 1/64 of the value above.
    const double tolerance = exact < 64 ? 0.0 : static_cast<double>(exact) / 64.0;
    EXPECT_LE(std::abs(static_cast<double>(got - exact)), tolerance)
        << what << ": p" << p << " exact " << exact << " got " << got;
  }
  const PerfStats s = c.stats();
  EXPECT_EQ(s.p50_ns, c.percentileNs(50.0));
  EXPECT_EQ(s.p99_ns, c.percentileNs(99.0));
}

TEST(Perf, BucketGeometryMatchesStatedResolution) {
  std::size_t previous = 0;
  for (std::uint64_t v = 0; v < 200000; v += 1 + v / 97) {
    const std::size_t b = PerfCounter::bucketOf(v);
    ASSERT_LT(b, PerfCounter::kBucketCount);
    EXPECT_GE(b, previous) << "bucketOf must be monotonic at " << v;
    previous = b;
    const std::uint64_t lo = PerfCounter::bucketLow(b);
    const std::uint64_t w = PerfCounter::bucketWidth(b);
    EXPECT_LE(lo, v);
    EXPECT_LT(v, lo + w) << "value " << v << " outside its bucket " << b;
    if (v < 64) {
      EXPECT_EQ(w, 1u);
    } else {
      EXPECT_LE(w * 32, lo) << "bucket " << b << " wider than 1/32 of its low edge";
    }
  }
  // Contiguous: each bucket starts where the previous one ends.
  for (std::size_t b = 1; b < PerfCounter::kBucketCount; ++b) {
    ASSERT_EQ(PerfCounter::bucketLow(b), PerfCounter::bucketLow(b - 1) + PerfCounter::bucketWidth(b - 1))
        << "gap before bucket " << b;
  }
  EXPECT_EQ(PerfCounter::bucketOf(std::uint64_t{1} << 50), PerfCounter::kBucketCount - 1);
}

TEST(Perf, PercentilesUniformMicroseconds) {
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<std::int64_t> d(1'000, 1'000'000);
  std::vector<std::int64_t> v(20000);
  for (auto& x : v) x = d(rng);
  expectWithinStatedAccuracy(v, "uniform 1us..1ms");
}

TEST(Perf, PercentilesLogNormalWithTail) {
  std::mt19937_64 rng(2);
  std::lognormal_distribution<double> d(std::log(2e6), 0.6);  // ~2 ms frame times
  std::vector<std::int64_t> v(50000);
  for (auto& x : v) x = static_cast<std::int64_t>(d(rng));
  for (int i = 0; i < 30; ++i) v[static_cast<std::size_t>(i) * 997] = 40'000'000 + i;  // stalls
  expectWithinStatedAccuracy(v, "lognormal");
}

TEST(Perf, PercentilesBimodal) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> fast(300e3, 20e3);
  std::normal_distribution<double> slow(9e6, 1e6);
  std::vector<std::int64_t> v(30000);
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = std::max<std::int64_t>(0, static_cast<std::int64_t>(i % 10 == 0 ? slow(rng) : fast(rng)));
  }
  expectWithinStatedAccuracy(v, "bimodal");
}

TEST(Perf, PercentilesExactForSmallValues) {
  std::mt19937_64 rng(4);
  std::uniform_int_distribution<std::int64_t> d(0, 63);
  std::vector<std::int64_t> v(5000);
  for (auto& x : v) x = d(rng);
  expectWithinStatedAccuracy(v, "0..63 ns");
}

TEST(Perf, CountMeanMinMaxAreExact) {
  PerfCounter c;
  EXPECT_EQ(c.stats().count, 0u);
  EXPECT_EQ(c.percentileNs(50), 0);
  const std::int64_t values[] = {5, 1'000, 123'456, 7, 9'999'999};
  std::int64_t sum = 0;
  for (auto v : values) {
    c.record(v);
    sum += v;
  }
  c.record(-3);  // clock misuse counts as zero
  const PerfStats s = c.stats();
  EXPECT_EQ(s.count, 6u);
  EXPECT_DOUBLE_EQ(s.mean_ns, static_cast<double>(sum) / 6.0);
  EXPECT_EQ(s.min_ns, 0);
  EXPECT_EQ(s.max_ns, 9'999'999);
  EXPECT_EQ(c.percentileNs(100), 9'999'999) << "p100 is clamped to the exact max";
  c.reset();
  EXPECT_EQ(c.stats().count, 0u);
  c.record(42);
  EXPECT_EQ(c.stats().min_ns, 42);
  EXPECT_EQ(c.stats().p50_ns, 42);
}

TEST(Perf, ScopedTimerAndClock) {
  std::int64_t previous = nowNs();
  for (int i = 0; i < 1000; ++i) {
    const std::int64_t t = nowNs();
    ASSERT_GE(t, previous) << "CLOCK_MONOTONIC went backwards";
    previous = t;
  }
  PerfCounter c;
  const std::int64_t before = nowNs();
  { ScopedPerf timer(c); }
  const std::int64_t outer = nowNs() - before;
  const PerfStats s = c.stats();
  EXPECT_EQ(s.count, 1u);
  EXPECT_GE(s.max_ns, 0);
  EXPECT_LE(s.max_ns, outer) << "the timed scope sits inside the outer clock pair";
}

TEST(Perf, RecordAndScopedTimerDoNotAllocate) {
  PerfRegistry registry(4);
  auto c = registry.add("stage");
  ASSERT_TRUE(c) << c.status().toString();
  registry.freeze();
  testsupport::AllocWatch watch;
  for (int i = 0; i < 10000; ++i) (*c)->record(i * 37);
  for (int i = 0; i < 100; ++i) ScopedPerf timer(**c);
  const PerfStats s = (*c)->stats();
  EXPECT_EQ(watch.allocations(), 0u);
  EXPECT_EQ(s.count, 10100u);
}

TEST(Perf, ReaderMayRunWhileWriterRecords) {
  PerfCounter c;
  std::atomic<bool> stop{false};
  std::uint64_t reads = 0;
  std::uint64_t went_down = 0;
  std::atomic<bool> started{false};
  std::thread reader([&] {
    std::uint64_t last = 0;
    do {
      const PerfStats s = c.stats();
      if (s.count < last) ++went_down;
      if (s.count > 0 && (s.p50_ns < s.min_ns || s.p99_ns > s.max_ns)) ++went_down;
      last = s.count;
      ++reads;
      started.store(true, std::memory_order_release);
    } while (!stop.load(std::memory_order_acquire));
  });
  while (!started.load(std::memory_order_acquire)) std::this_thread::yield();
  for (int i = 0; i < 200000; ++i) c.record(1000 + i % 5000);
  stop.store(true, std::memory_order_release);
  reader.join();
  EXPECT_EQ(went_down, 0u);
  EXPECT_GT(reads, 0u);
  EXPECT_EQ(c.stats().count, 200000u);
}

TEST(PerfRegistry, RejectsBadRegistrationsWithClearErrors) {
  PerfRegistry registry(2);
  auto a = registry.add("track.align");
  ASSERT_TRUE(a);
  auto dup = registry.add("track.align");
  ASSERT_FALSE(dup);
  EXPECT_NE(dup.status().message().find("track.align"), std::string::npos);
  EXPECT_NE(dup.status().message().find("already"), std::string::npos);
  EXPECT_FALSE(registry.add(""));
  EXPECT_FALSE(registry.add("bad,name"));
  ASSERT_TRUE(registry.add("map.update"));
  auto full = registry.add("third");
  ASSERT_FALSE(full);
  EXPECT_EQ(full.status().code(), Errc::kFull);
  EXPECT_NE(full.status().message().find("third"), std::string::npos);

  PerfRegistry frozen(4);
  frozen.freeze();
  auto late = frozen.add("late");
  ASSERT_FALSE(late);
  EXPECT_NE(late.status().message().find("frozen"), std::string::npos);

  EXPECT_EQ(registry.find("map.update"), &registry.at(1));
  EXPECT_EQ(registry.find("nope"), nullptr);
}

TEST(PerfRegistry, SummaryAndCsv) {
  PerfRegistry registry(3);
  PerfCounter* align = *registry.add("align");
  PerfCounter* latency = *registry.add("capture_to_pose");
  for (int i = 1; i <= 100; ++i) align->record(i * 1000);
  latency->record(5'000'000);
  registry.freeze();

  const std::string table = registry.summaryTable();
  EXPECT_NE(table.find("align"), std::string::npos);
  EXPECT_NE(table.find("capture_to_pose"), std::string::npos);
  EXPECT_NE(table.find("p99_us"), std::string::npos);

  const std::string path = ::testing::TempDir() + "flyvo_perf_test.csv";
  ASSERT_TRUE(registry.writeCsv(path).isOk());
  std::ifstream in(path);
  std::string header, row1, row2, extra;
  std::getline(in, header);
  std::getline(in, row1);
  std::getline(in, row2);
  EXPECT_FALSE(std::getline(in, extra));
  EXPECT_EQ(header, "name,count,mean_ns,min_ns,p50_ns,p99_ns,max_ns");
  // align: 1..100 us; p50 = 50 us and p99 = 99 us within 1/64, max exact.
  std::stringstream ss(row1);
  std::string name, count, mean, mn, p50, p99, mx;
  std::getline(ss, name, ',');
  std::getline(ss, count, ',');
  std::getline(ss, mean, ',');
  std::getline(ss, mn, ',');
  std::getline(ss, p50, ',');
  std::getline(ss, p99, ',');
  std::getline(ss, mx, ',');
  EXPECT_EQ(name, "align");
  EXPECT_EQ(count, "100");
  EXPECT_DOUBLE_EQ(std::stod(mean), 50500.0);
  EXPECT_EQ(mn, "1000");
  EXPECT_NEAR(std::stod(p50), 50000.0, 50000.0 / 64);
  EXPECT_NEAR(std::stod(p99), 99000.0, 99000.0 / 64);
  EXPECT_EQ(mx, "100000");
  EXPECT_EQ(row2.rfind("capture_to_pose,1,", 0), 0u) << row2;

  const Status bad = registry.writeCsv("/nonexistent-dir/flyvo/perf.csv");
  ASSERT_FALSE(bad.isOk());
  EXPECT_EQ(bad.code(), Errc::kIo);
  EXPECT_NE(bad.message().find("/nonexistent-dir/flyvo/perf.csv"), std::string::npos);
}

}  // namespace
}  // namespace flyvo
