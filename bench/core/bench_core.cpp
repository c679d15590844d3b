// Ring throughput and latency between two pinned threads, perf-counter record cost, and the
// MAVLink encode cost. Run: bench_core --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>
#include <pthread.h>
#include <sched.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "flyvo/core/perf.h"
#include "flyvo/core/spsc_ring.h"
#include "flyvo/output/mavlink.h"

namespace flyvo {
namespace {

// Best effort: a machine with one core (or a restricted cpuset) just runs unpinned.
void pinThisThread(int cpu) {
  const int n = static_cast<int>(std::thread::hardware_concurrency());
  if (n <= 0) return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu % n, &set);
  (void)pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

void unpinThisThread() {
  cpu_set_t set;
  CPU_ZERO(&set);
  const int n = static_cast<int>(std::thread::hardware_concurrency());
  for (int i = 0; i < n; ++i) CPU_SET(i, &set);
  (void)pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

void reportPercentiles(benchmark::State& state, const PerfCounter& c) {
  const PerfStats s = c.stats();
  state.counters["p50_ns"] = static_cast<double>(s.p50_ns);
  state.counters["p99_ns"] = static_cast<double>(s.p99_ns);
  state.counters["max_ns"] = static_cast<double>(s.max_ns);
}

// One-way throughput: the producer pushes as fast as the consumer drains.
void BM_SpscRingThroughput(benchmark::State& state) {
  auto ring = std::make_unique<SpscRing<std::uint64_t, 1023>>();
  std::atomic<bool> stop{false};
  std::uint64_t consumed_sum = 0;
  std::thread consumer([&] {
    pinThisThread(1);
    std::uint64_t v = 0;
    std::uint64_t sum = 0;
    for (;;) {
      if (ring->try_pop(v)) {
        sum += v;
      } else if (stop.load(std::memory_order_acquire)) {
        while (ring->try_pop(v)) sum += v;
        break;
      }
    }
    consumed_sum = sum;
  });
  pinThisThread(0);
  std::uint64_t i = 0;
  std::uint64_t sum = 0;
  for (auto _ : state) {
    while (!ring->try_push(i)) {
    }
    sum += i;
    ++i;
  }
  stop.store(true, std::memory_order_release);
  consumer.join();
  unpinThisThread();
  if (consumed_sum != sum) state.SkipWithError("checksum mismatch");
  state.SetItemsProcessed(static_cast<std::int64_t>(i));
}
BENCHMARK(BM_SpscRingThroughput)->UseRealTime();

// Round trip through two rings and an echo thread: the hand-off latency a stage pays twice.
void BM_SpscRingRoundTrip(benchmark::State& state) {
  auto to_echo = std::make_unique<SpscRing<std::uint64_t, 15>>();
  auto back = std::make_unique<SpscRing<std::uint64_t, 15>>();
  std::atomic<bool> stop{false};
  std::thread echo([&] {
    pinThisThread(1);
    std::uint64_t v = 0;
    while (!stop.load(std::memory_order_acquire)) {
      if (to_echo->try_pop(v)) {
        while (!back->try_push(v)) {
        }
      }
    }
  });
  pinThisThread(0);
  auto latency = std::make_unique<PerfCounter>();
  std::uint64_t i = 0;
  std::uint64_t v = 0;
  for (auto _ : state) {
    const std::int64_t t0 = nowNs();
    while (!to_echo->try_push(i)) {
    }
    while (!back->try_pop(v)) {
    }
    latency->record(nowNs() - t0);
    if (v != i) state.SkipWithError("echo out of order");
    ++i;
  }
  stop.store(true, std::memory_order_release);
  echo.join();
  unpinThisThread();
  reportPercentiles(state, *latency);
}
BENCHMARK(BM_SpscRingRoundTrip)->UseRealTime();

void BM_NowNs(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(nowNs());
}
BENCHMARK(BM_NowNs);

void BM_PerfRecord(benchmark::State& state) {
  auto c = std::make_unique<PerfCounter>();
  std::int64_t d = 1000;
  for (auto _ : state) {
    c->record(d);
    d = (d * 1103515245 + 12345) & 0xFFFFFF;  // spread over buckets
  }
  benchmark::DoNotOptimize(c->count());
}
BENCHMARK(BM_PerfRecord);

// What a stage pays to be timed: a clock read pair plus record().
void BM_ScopedPerf(benchmark::State& state) {
  auto c = std::make_unique<PerfCounter>();
  for (auto _ : state) {
    ScopedPerf timer(*c);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_ScopedPerf);

void BM_PerfStats(benchmark::State& state) {
  auto c = std::make_unique<PerfCounter>();
  for (int i = 0; i < 100000; ++i) c->record(i * 97);
  for (auto _ : state) benchmark::DoNotOptimize(c->stats());
}
BENCHMARK(BM_PerfStats);

void BM_MavlinkEncodeOdometry(benchmark::State& state) {
  output::mavlink::Encoder enc(1, output::mavlink::kMavCompIdVisualInertialOdometry);
  std::array<std::uint8_t, output::mavlink::kMaxFrameLen> out{};
  const SE3 T_ned_b(Eigen::Quaterniond(0.9, 0.1, 0.2, 0.3), Eigen::Vector3d(1, 2, 3));
  std::int64_t t_ns = 0;
  for (auto _ : state) {
    const output::mavlink::Odometry m = output::mavlink::makeOdometry(t_ns += 14'285'714, T_ned_b, 0, 90);
    auto n = enc.encode(m, out);
    benchmark::DoNotOptimize(n);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_MavlinkEncodeOdometry);

}  // namespace
}  // namespace flyvo

BENCHMARK_MAIN();
