// Cost of scoring a trajectory: association alone, and the whole evaluate() (association,
// Sim(3) alignment, ATE, RPE over five lengths, per-frame RPE, scale stretches), on synthetic
// trajectories of EuRoC-like (3k poses) to long-run (30k poses) size.

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "flyvo/eval/eval.h"

namespace {

using flyvo::SE3;
using flyvo::Trajectory;

// A rising spiral at 20 Hz with a little noise, so RPE and alignment do real work.
Trajectory spiral(int n, std::uint32_t seed, double noise_m) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, noise_m);
  Trajectory traj(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double a = 0.01 * i;
    const Eigen::Vector3d p(4.0 * std::cos(a) + normal(rng), 4.0 * std::sin(a) + normal(rng), 0.001 * i + normal(rng));
    traj[static_cast<std::size_t>(i)] = {50'000'000LL * i, SE3(flyvo::expSO3(Eigen::Vector3d(0.0, 0.0, a)), p)};
  }
  return traj;
}

void BM_Associate(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Trajectory gt = spiral(n, 1, 0.0);
  Trajectory est = spiral(n, 2, 0.02);
  for (std::size_t i = 0; i < est.size(); ++i) est[i].t_ns += 256;  // EuRoC-style offsets
  for (auto _ : state) {
    auto a = flyvo::eval::associate(est, gt, {});
    benchmark::DoNotOptimize(a);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Associate)->Arg(3000)->Arg(30000)->Unit(benchmark::kMicrosecond);

void BM_Evaluate(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Trajectory gt = spiral(n, 1, 0.0);
  const Trajectory est = spiral(n, 2, 0.02);
  flyvo::eval::EvalOptions options;
  options.alignment.mode = flyvo::eval::AlignMode::kSim3;
  for (auto _ : state) {
    auto m = flyvo::eval::evaluate(est, gt, options);
    if (!m) state.SkipWithError(m.status().toString().c_str());
    benchmark::DoNotOptimize(m);
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Evaluate)->Arg(3000)->Arg(30000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
