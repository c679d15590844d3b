// One pose-graph optimisation: 1,000 keyframes in five laps of a flight drifting in scale and
// yaw, with 20 loops (five in each lap after the first), from the odometry's poses; and the
// same with one wrong loop among them (two solves). Run:
//   bench_pose_graph --benchmark_counters_tabular=true
// Instructions, one optimisation (callgrind counts the set-up too; read ceres::Solve's
// inclusive figure):
//   valgrind --tool=callgrind bench_pose_graph --benchmark_filter='BM_Optimise$'
//     --benchmark_min_time=0 --benchmark_repetitions=1   (one command line)
#include <benchmark/benchmark.h>

#include <numbers>

#include "drift_chain.h"
#include "flyvo/loop/pose_graph.h"
#include "thread_pin.h"

namespace flyvo::loop {
namespace {

constexpr int kKeyframes = 1000;
constexpr int kLaps = 5;
constexpr int kLoopsPerLap = 5;

Matrix7d loopInformation() {
  Vector7d sigma;
  sigma << Eigen::Vector3d::Constant(0.05), Eigen::Vector3d::Constant(0.5 * std::numbers::pi / 180.0), 0.02;
  return sigma.cwiseInverse().cwiseAbs2().asDiagonal();
}

FrameId idOf(int k) { return FrameId(k); }

void optimiseChain(benchmark::State& state, bool with_wrong_loop) {
  testsupport::pinToOneCpu();
  testsupport::DriftChainSpec spec;
  spec.keyframes = kKeyframes;
  spec.laps = kLaps;
  const testsupport::DriftChain chain = testsupport::makeDriftChain(spec);
  PoseGraphParams params;
  params.max_solver_time_s = 10.0;  // iterations bound it, as in the tests
  OptimiseSummary last;
  for (auto _ : state) {
    state.PauseTiming();
    PoseGraph graph;
    if (!graph.configure(params) ||
        !testsupport::feedChain(graph, chain, kLaps, kLoopsPerLap, loopInformation(), idOf) ||
        (with_wrong_loop && !graph.addLoop(idOf(30), idOf(330), Sim3(), loopInformation()))) {
      state.SkipWithError("could not build the graph");
      return;
    }
    state.ResumeTiming();
    Result<OptimiseSummary> s = graph.optimise();
    if (!s) {
      state.SkipWithError(s.status().toString().c_str());
      return;
    }
    last = *s;
  }
  state.counters["nodes"] = last.nodes;
  state.counters["loops"] = last.loops;
  state.counters["rejected"] = last.loops_rejected;
  state.counters["iterations"] = last.iterations;
  state.counters["converged"] = last.converged ? 1 : 0;
}

void BM_Optimise(benchmark::State& state) { optimiseChain(state, false); }
void BM_OptimiseWithWrongLoop(benchmark::State& state) { optimiseChain(state, true); }

BENCHMARK(BM_Optimise)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OptimiseWithWrongLoop)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace flyvo::loop

BENCHMARK_MAIN();
