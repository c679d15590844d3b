// Depth filter cost per frame: the pure Gaussian x Beta update, and DepthFilter::update() over
// N seeds of one keyframe on rendered 752x480 frames (a downward camera over the relief
// terrain of tests/support/terrain_scene.h). Seeds are warmed by two updates first, so the timed frame mixes long
// epipolar segments (young seeds) and short ones, as in flight. Reports mean (Google Benchmark) and p50 / p99 / max per
// update() call as counters, in microseconds.
//
//   bench_depth_filter --benchmark_filter=Update
//   valgrind --tool=callgrind --toggle-collect='*timedUpdate*' bench_depth_filter
//     --benchmark_filter='Update/150' --benchmark_min_time=0.01        (one line)
// Instructions per frame = collected Ir / calls of timedUpdate (callgrind_annotate --tree=caller).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "flyvo/mapping/depth_filter.h"
#include "flyvo/vision/pyramid.h"
#include "terrain_scene.h"

namespace {

using namespace flyvo;
using flyvo::mapping::ConvergedPoint;
using flyvo::mapping::DepthFilter;
using flyvo::mapping::DepthFilterConfig;
using flyvo::mapping::SeedPixel;
using flyvo::mapping::SeedState;

struct Frames {
  static constexpr int kFrames = 5;
  CameraModel cam;
  SE3 T_w_ref;
  std::array<SE3, kFrames> poses;
  std::array<vision::ImagePyramid, kFrames + 1> pyr;  // [0] is the keyframe
  std::array<std::array<ImageView8, 4>, kFrames + 1> views{};

  Frames() {
    cam = testsupport::pinholeCamera(752, 480, 458.0);
    testsupport::TerrainScene& scene = testsupport::TerrainScene::relief();
    T_w_ref = testsupport::downwardPose({0, 0, 3.0});
    Image8 img;
    for (int k = 0; k <= kFrames; ++k) {
      const SE3 T = k == 0 ? T_w_ref : testsupport::downwardPose({0.04 * k, 0.01 * k, 3.0});
      if (k > 0) poses[static_cast<std::size_t>(k - 1)] = T;
      scene.render(cam, T, &img);
      auto& p = pyr[static_cast<std::size_t>(k)];
      if (!p.configure(img.width(), img.height(), 4).isOk() || !p.build(img.view().asConst()).isOk()) std::abort();
      for (int l = 0; l < 4; ++l) views[static_cast<std::size_t>(k)][static_cast<std::size_t>(l)] = p.level(l);
    }
  }
  std::span<const ImageView8> level(int k) const { return views[static_cast<std::size_t>(k)]; }
};

const Frames& frames() {
  static const Frames f;
  return f;
}

std::vector<SeedPixel> pixels(const CameraModel& cam, int n) {
  // An even spread of n pixels, like one corner per grid cell.
  std::vector<SeedPixel> px;
  const double aspect = static_cast<double>(cam.width - 80) / (cam.height - 80);
  const int cols = std::max(1, static_cast<int>(std::lround(std::sqrt(n * aspect))));
  const int rows = (n + cols - 1) / cols;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols && static_cast<int>(px.size()) < n; ++c) {
      SeedPixel p;
      p.px =
          Eigen::Vector2d(40.0 + (cam.width - 80.0) * (c + 0.5) / cols, 40.0 + (cam.height - 80.0) * (r + 0.5) / rows);
      px.push_back(p);
    }
  }
  return px;
}

// The timed call on its own, so callgrind can count just it (--toggle-collect='*timedUpdate*').
[[gnu::noinline]] flyvo::Result<flyvo::mapping::UpdateSummary> timedUpdate(DepthFilter& df,
                                                                           std::span<const ImageView8> pyr,
                                                                           const SE3& T_w_cur,
                                                                           std::span<ConvergedPoint> out) {
  return df.update(pyr, T_w_cur, out);
}

void BM_UpdateSeed(benchmark::State& state) {
  SeedState s{0.5, 0.01, 10, 10, 2.0};
  double x = 0.55;
  for (auto _ : state) {
    const SeedState u = updateSeed(s, x, 0.0025);
    benchmark::DoNotOptimize(u);
    x = x > 0.6 ? 0.45 : x + 1e-4;
  }
}
BENCHMARK(BM_UpdateSeed);

void BM_DepthFilterUpdate(benchmark::State& state) {
  const Frames& f = frames();
  const int n = static_cast<int>(state.range(0));
  DepthFilterConfig cfg;
  cfg.capacity = n;
  auto df = DepthFilter::create(cfg, f.cam);
  if (!df.isOk()) {
    state.SkipWithError(df.status().toString().c_str());
    return;
  }
  const std::vector<SeedPixel> px = pixels(f.cam, n);
  std::vector<ConvergedPoint> out(static_cast<std::size_t>(n));
  std::vector<double> us;
  us.reserve(100000);
  long measured = 0;
  for (auto _ : state) {
    state.PauseTiming();
    df->removeKeyframe(FrameId(1));
    if (!df->addKeyframe(FrameId(1), f.T_w_ref, f.level(0), px, 3.0, 1.5).isOk()) std::abort();
    for (int k = 1; k <= 2; ++k) {
      if (!df->update(f.level(k), f.poses[static_cast<std::size_t>(k - 1)], out).isOk()) std::abort();
    }
    const int k = 3 + static_cast<int>(us.size() % 3);
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    auto r = timedUpdate(*df, f.level(k), f.poses[static_cast<std::size_t>(k - 1)], out);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(r);
    measured += r->measured;
    if (us.size() < us.capacity()) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  std::sort(us.begin(), us.end());
  if (!us.empty()) {
    state.counters["p50_us"] = us[us.size() / 2];
    state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
    state.counters["max_us"] = us.back();
    state.counters["frames"] = static_cast<double>(us.size());
    state.counters["measured_per_frame"] = static_cast<double>(measured) / static_cast<double>(us.size());
  }
  state.counters["seeds"] = n;
}
BENCHMARK(BM_DepthFilterUpdate)->Arg(150)->Arg(500)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
