// Loop detection and Sim(3) verification per keyframe (issue target: at most 5 ms mean on this
// machine): the second lap of `revisit` (rendered, exact map points, its world drifted) against
// a database holding the first lap, every keyframe through LoopDetector::addKeyframe (ORB, BoW,
// query, islands, consistency and, when consistent, verification). Counters: mean and p99 of
// one keyframe, and the loops accepted.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "flyvo/loop/loop_detector.h"
#include "flyvo/synth/synth.h"
#include "reloc_map_util.h"

namespace {

using flyvo::CameraModel;
using flyvo::Sim3;
using flyvo::reloc::testing::RenderedKeyframe;

constexpr int kLap = 30;  // keyframes per lap, 0.5 s apart

struct Laps {
  CameraModel camera;
  std::vector<RenderedKeyframe> first, second;
  flyvo::reloc::Vocabulary vocabulary;
};

const Laps& laps() {
  static const Laps* l = [] {
    auto* out = new Laps();
    out->camera = flyvo::reloc::testing::pinholeCamera();
    auto voc = flyvo::reloc::Vocabulary::load(FLYVO_VOCAB_FILE);
    if (voc) out->vocabulary = std::move(*voc);
    const flyvo::synth::Scenario scenario(flyvo::synth::ScenarioKind::kRevisit);
    auto world = flyvo::reloc::testing::World::make(21, out->camera);
    const Sim3 drift(Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d(0.4, -0.2, 0.1), 1.03);
    for (int i = 0; i < kLap; ++i) {
      RenderedKeyframe a, b;
      if (!world || !world->keyframe(0.5 * i, scenario.T_w_c(0.5 * i), 300, &a)) break;
      if (!world->keyframe(30.0 + 0.5 * i, scenario.T_w_c(30.0 + 0.5 * i), 300, &b)) break;
      b.T_w_c = drift.applyToPose(b.T_w_c);
      for (Eigen::Vector3d& p : b.p_w) p = drift * p;
      out->first.push_back(std::move(a));
      out->second.push_back(std::move(b));
    }
    return out;
  }();
  return *l;
}

void BM_LoopDetectionPerKeyframe(benchmark::State& state) {
  const Laps& l = laps();
  if (l.second.empty() || l.vocabulary.empty()) {
    state.SkipWithError("no rendered keyframes or vocabulary");
    return;
  }
  flyvo::loop::LoopDetectorConfig c;
  c.exclude_recent_keyframes = 5;
  std::vector<double> ms;
  double loops = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    auto d = flyvo::loop::LoopDetector::create(c, l.vocabulary, l.camera);
    if (!d) {
      state.SkipWithError(d.status().toString().c_str());
      return;
    }
    std::int64_t id = 0;
    for (const RenderedKeyframe& kf : l.first)
      (void)(*d)->addKeyframe(id++, static_cast<std::int64_t>(kf.t_s * 1e9), kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
    state.ResumeTiming();
    for (const RenderedKeyframe& kf : l.second) {
      const auto t0 = std::chrono::steady_clock::now();
      const flyvo::loop::LoopResult r =
          (*d)->addKeyframe(id++, static_cast<std::int64_t>(kf.t_s * 1e9), kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      loops += r.accepted ? 1.0 : 0.0;
      benchmark::DoNotOptimize(r);
    }
  }
  std::sort(ms.begin(), ms.end());
  double mean = 0.0;
  for (double v : ms) mean += v;
  mean /= static_cast<double>(ms.size());
  state.counters["keyframe_ms_mean"] = mean;
  state.counters["keyframe_ms_p99"] = ms[static_cast<std::size_t>(0.99 * static_cast<double>(ms.size() - 1))];
  state.counters["loops_per_lap"] = loops / static_cast<double>(state.iterations());
  state.SetItemsProcessed(static_cast<std::int64_t>(ms.size()));
}
BENCHMARK(BM_LoopDetectionPerKeyframe)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace

BENCHMARK_MAIN();
