// Render speed of the synthetic camera: one 752x480 frame (per-pixel ray cast + trilinear
// texture), with motion blur, and terrain generation. Single thread; a sequence uses one
// renderer per core.

#include <benchmark/benchmark.h>

#include <memory>

#include "flyvo/synth/synth.h"

namespace flyvo::synth {
namespace {

const Terrain& defaultTerrain() {
  static const std::unique_ptr<Terrain> terrain = [] {
    auto t = Terrain::generate(TerrainConfig{});
    return t ? std::move(*t) : nullptr;
  }();
  return *terrain;
}

void BM_RenderFrame(benchmark::State& state) {
  const auto kind = static_cast<ScenarioKind>(state.range(0));
  auto r = Renderer::create(defaultTerrain(), defaultCamera());
  if (!r) {
    state.SkipWithError(r.status().message().c_str());
    return;
  }
  const Scenario sc(kind);
  Image8 image(752, 480);
  ImageT<float> depth(752, 480);
  FrameParams p;
  p.read_noise_dn = 1.0;
  p.shot_dn_per_e = 0.05;
  std::int64_t i = 0;
  for (auto _ : state) {
    // Walk the trajectory so caches see realistic frame-to-frame motion.
    const SE3 T_w_c = sc.T_w_c(static_cast<double>(i++ % 4200) / 70.0);
    if (!(*r)->render(T_w_c, p, image.view(), depth.view())) state.SkipWithError("render failed");
    benchmark::DoNotOptimize(image.data());
  }
  state.SetLabel(scenarioName(kind));
  state.counters["Mpix/s"] =
      benchmark::Counter(752.0 * 480.0 * static_cast<double>(state.iterations()) / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderFrame)->DenseRange(0, 4)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderBlurred5(benchmark::State& state) {
  auto r = Renderer::create(defaultTerrain(), defaultCamera());
  if (!r) {
    state.SkipWithError(r.status().message().c_str());
    return;
  }
  const Scenario sc(ScenarioKind::kAggressive);
  Image8 image(752, 480);
  std::int64_t i = 0;
  SE3 poses[5];
  for (auto _ : state) {
    const double t = static_cast<double>(i++ % 4200) / 70.0;
    for (int k = 0; k < 5; ++k) poses[k] = sc.T_w_c(t + 0.001 * k);
    if (!(*r)->renderBlurred(poses, 5, {}, image.view())) state.SkipWithError("render failed");
    benchmark::DoNotOptimize(image.data());
  }
}
BENCHMARK(BM_RenderBlurred5)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TerrainGenerate(benchmark::State& state) {
  TerrainConfig c;
  c.size_log2 = static_cast<int>(state.range(0));
  for (auto _ : state) {
    auto t = Terrain::generate(c);
    benchmark::DoNotOptimize(t);
  }
  state.SetLabel("2 threads");
}
BENCHMARK(BM_TerrainGenerate)->Arg(10)->Arg(12)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
}  // namespace flyvo::synth

BENCHMARK_MAIN();
