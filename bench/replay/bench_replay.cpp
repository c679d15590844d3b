// Replay throughput: image decoding per dataset, dataset opening, trajectory parsing and the
// replay camera's dequeue/requeue loop, with per-frame latency percentiles (p50/p99/max).
// Run: build/<dir>/bench/replay/bench_replay [--benchmark_filter=...]; FLYVO_DATA_DIR picks
// the data folder.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include "data.h"
#include "flyvo/core/clock.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "flyvo/io/trajectory_io.h"
#include "thread_pin.h"

namespace {

using flyvo::testsupport::dataPath;

const char* kSets[] = {"euroc_v1_01_easy_micro", "kitti_odometry_07_first160", "uzh_vamr_ex1_checkerboard_first400"};

void setPercentiles(benchmark::State& state, std::vector<std::int64_t>* latencies_ns) {
  if (latencies_ns->empty()) return;
  std::sort(latencies_ns->begin(), latencies_ns->end());
  auto at = [&](double q) {
    const std::size_t k =
        std::min(latencies_ns->size() - 1, static_cast<std::size_t>(q * static_cast<double>(latencies_ns->size())));
    return static_cast<double>((*latencies_ns)[k]) * 1e-6;
  };
  state.counters["p50_ms"] = at(0.50);
  state.counters["p99_ms"] = at(0.99);
  state.counters["max_ms"] = static_cast<double>(latencies_ns->back()) * 1e-6;
}

// Pins the thread and opens the benchmark's dataset (its argument picks one of kSets), labelled
// with its format; on failure the benchmark is skipped with the reason.
flyvo::Result<flyvo::hal::Dataset> openBenchSet(benchmark::State& state) {
  flyvo::testsupport::pinToOneCpu();
  flyvo::Result<flyvo::hal::Dataset> d = flyvo::hal::openDataset(dataPath(kSets[state.range(0)]));
  if (d)
    state.SetLabel(flyvo::hal::datasetFormatName(d->format));
  else
    state.SkipWithError(d.status().toString().c_str());
  return d;
}

void BM_LoadFrame(benchmark::State& state) {
  flyvo::Result<flyvo::hal::Dataset> d = openBenchSet(state);
  if (!d) return;
  flyvo::Image8 image(d->camera.width, d->camera.height);
  std::vector<std::int64_t> latencies;
  latencies.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const std::int64_t t0 = flyvo::nowNs();
    flyvo::Status s = flyvo::hal::loadFrame(*d, i, &image);
    if (latencies.size() < latencies.capacity()) latencies.push_back(flyvo::nowNs() - t0);
    if (!s) {
      state.SkipWithError(s.toString().c_str());
      return;
    }
    benchmark::DoNotOptimize(image.data());
    i = (i + 1) % d->frames.size();
  }
  state.SetItemsProcessed(state.iterations());
  setPercentiles(state, &latencies);
}
BENCHMARK(BM_LoadFrame)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

void BM_OpenDataset(benchmark::State& state) {
  flyvo::testsupport::pinToOneCpu();
  const std::string path = dataPath(kSets[state.range(0)]);
  for (auto _ : state) {
    flyvo::Result<flyvo::hal::Dataset> d = flyvo::hal::openDataset(path);
    if (!d) {
      state.SkipWithError(d.status().toString().c_str());
      return;
    }
    benchmark::DoNotOptimize(d->frames.data());
  }
}
BENCHMARK(BM_OpenDataset)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

void BM_ReadEurocGroundTruth(benchmark::State& state) {
  flyvo::testsupport::pinToOneCpu();
  const std::string path = dataPath("euroc_v1_01_easy_micro/groundtruth/V1_01_easy.csv");
  std::size_t poses = 0;
  for (auto _ : state) {
    flyvo::Result<flyvo::Trajectory> t = flyvo::io::readEurocCsv(path);
    if (!t) {
      state.SkipWithError(t.status().toString().c_str());
      return;
    }
    poses = t->size();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(poses));
}
BENCHMARK(BM_ReadEurocGroundTruth)->Unit(benchmark::kMillisecond);

// Free-running replay of the EuRoC excerpt, rewinding at the end: dequeue + requeue per frame.
void BM_ReplayDequeue(benchmark::State& state) {
  flyvo::Result<flyvo::hal::Dataset> d = openBenchSet(state);
  if (!d) return;
  flyvo::hal::ReplayCamera camera(std::move(*d));
  flyvo::hal::StreamConfig config;
  if (camera.configure(config).status == flyvo::hal::ConfigStatus::kInvalid || !camera.start()) {
    state.SkipWithError("replay camera did not start");
    return;
  }
  std::vector<std::int64_t> latencies;
  latencies.reserve(1 << 16);
  flyvo::hal::FrameView frame;
  for (auto _ : state) {
    const std::int64_t t0 = flyvo::nowNs();
    flyvo::hal::DequeueResult r = camera.dequeue(-1, &frame);
    if (r == flyvo::hal::DequeueResult::kEndOfStream) {
      camera.stop();
      (void)camera.start();
      r = camera.dequeue(-1, &frame);
    }
    if (latencies.size() < latencies.capacity()) latencies.push_back(flyvo::nowNs() - t0);
    if (r != flyvo::hal::DequeueResult::kFrame) {
      state.SkipWithError(camera.lastError().toString().c_str());
      return;
    }
    camera.requeue(frame);
  }
  state.SetItemsProcessed(state.iterations());
  setPercentiles(state, &latencies);
}
BENCHMARK(BM_ReplayDequeue)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
