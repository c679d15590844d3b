// HAL hot paths: pixel conversion and the V4L2 dequeue/requeue cycle against the fake device
// (backend overhead only: the fake does not draw pixels here). Runs pinned to one CPU.
#include <benchmark/benchmark.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "fake_v4l2_device.h"
#include "flyvo/core/clock.h"
#include "flyvo/hal/pixel_convert.h"
#include "flyvo/hal/v4l2/v4l2_camera.h"
#include "thread_pin.h"

namespace flyvo::hal {
namespace {

constexpr int kW = 752;
constexpr int kH = 480;

void BM_Gray16ToGray8(benchmark::State& state) {
  testsupport::pinToOneCpu();
  std::vector<std::uint16_t> src(static_cast<std::size_t>(kW * kH));
  for (std::size_t i = 0; i < src.size(); ++i) src[i] = static_cast<std::uint16_t>((i * 7) & 0x3FF);
  std::vector<std::uint8_t> dst(static_cast<std::size_t>(kW * kH));
  for (auto _ : state) {
    gray16ToGray8(src.data(), kW, kW, kH, static_cast<int>(state.range(0)), dst.data(), kW);
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH * 2);
  state.SetLabel("752x480");
}
BENCHMARK(BM_Gray16ToGray8)->Arg(10)->Arg(12)->Arg(16);

void BM_YuyvToGray8(benchmark::State& state) {
  testsupport::pinToOneCpu();
  std::vector<std::uint8_t> src(static_cast<std::size_t>(kW * kH * 2));
  for (std::size_t i = 0; i < src.size(); ++i) src[i] = static_cast<std::uint8_t>(i * 13);
  std::vector<std::uint8_t> dst(static_cast<std::size_t>(kW * kH));
  for (auto _ : state) {
    yuyvToGray8(src.data(), kW * 2, kW, kH, dst.data(), kW);
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH * 2);
  state.SetLabel("752x480");
}
BENCHMARK(BM_YuyvToGray8);

// One frame through the backend: poll, DQBUF, sequence/timestamp bookkeeping, conversion
// (for Y10), requeue. Reports per-frame latency percentiles besides the mean.
void BM_V4l2DequeueRequeue(benchmark::State& state) {
  testsupport::pinToOneCpu();
  const std::uint32_t fourcc = state.range(0) == 0 ? V4L2_PIX_FMT_GREY : V4L2_PIX_FMT_Y10;
  testing::FakeV4l2Config fc;
  fc.formats = {fourcc};
  fc.fill_pixels = false;
  testing::FakeV4l2Device fake(fc);
  V4l2Options o;
  o.device_path = fc.path;
  o.syscalls = &fake;
  V4l2Camera cam(o);
  StreamConfig s;
  s.width = kW;
  s.height = kH;
  s.format = state.range(0) == 0 ? PixelFormat::kGray8 : PixelFormat::kGray16;
  if (cam.configure(s).status == ConfigStatus::kInvalid || !cam.start().isOk()) {
    state.SkipWithError("fake device did not configure");
    return;
  }
  std::vector<std::int64_t> lat;
  lat.reserve(1 << 20);
  for (auto _ : state) {
    const std::int64_t t0 = nowNs();
    FrameView f;
    if (cam.dequeue(100'000'000, &f) != DequeueResult::kFrame) {
      state.SkipWithError("no frame");
      break;
    }
    benchmark::DoNotOptimize(f.gray8.data);
    cam.requeue(f);
    if (lat.size() < lat.capacity()) lat.push_back(nowNs() - t0);
  }
  if (!lat.empty()) {
    std::sort(lat.begin(), lat.end());
    auto pct = [&](double p) {
      return static_cast<double>(lat[static_cast<std::size_t>(p * static_cast<double>(lat.size() - 1))]);
    };
    state.counters["p50_ns"] = pct(0.5);
    state.counters["p99_ns"] = pct(0.99);
    state.counters["max_ns"] = static_cast<double>(lat.back());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(state.range(0) == 0 ? "GREY 752x480" : "Y10->8 752x480");
}
BENCHMARK(BM_V4l2DequeueRequeue)->Arg(0)->Arg(1);

}  // namespace
}  // namespace flyvo::hal

BENCHMARK_MAIN();
