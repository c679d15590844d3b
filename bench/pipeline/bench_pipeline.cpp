// The pipeline as it flies and as it replays, on a survey flight rendered once into memory and
// delivered ping-pong (forward, then back) so a few hundred frames make a long, continuous flight:
//  - BM_Live70Hz: threaded, latest frame wins, frames handed out at 70 Hz like a live camera.
//    Counters: capture-to-pose latency p50/p99/max (ms, the pipeline's own counter), frames
//    captured / tracked / dropped stale / dropped for want of a slot, valid poses.
//  - BM_LosslessReplay: full speed, every frame tracked in order, sequential and threaded runs
//    interleaved in the same benchmark run so the ratio compares like with like on a shared
//    machine. Counters: frames/s of each mode (median of the rounds) and threaded/sequential.
// Each benchmark is one long iteration (Iterations(1)): a flight is not a micro-operation.
// Run: build/<dir>/bench/pipeline/bench_pipeline [--benchmark_filter=...]  (under 2 min)

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "flyvo/core/clock.h"
#include "flyvo/hal/paced_camera.h"
#include "flyvo/pipeline/pipeline.h"
#include "flyvo/synth/synth.h"
#include "memory_camera.h"

namespace {

using flyvo::output::PoseMsg;
using flyvo::pipeline::Pipeline;
using flyvo::pipeline::PipelineConfig;
using flyvo::testsupport::MemoryCamera;

constexpr double kRateHz = 70.0;
constexpr std::int64_t kT0Ns = 1'000'000'000;
// Initialisation takes about 80 frames; the rest is tracking. Rendering is most of the
// start-up time (about 0.1 s a frame on a loaded 2-core machine), hence not more.
constexpr int kRenderedFrames = 240;
constexpr std::int64_t kLiveFrames = 1050;   // 15 s at 70 Hz
constexpr std::int64_t kReplayFrames = 420;  // per run
constexpr int kReplayRounds = 3;             // sequential + threaded, interleaved

struct Survey {
  flyvo::CameraModel cam;
  std::vector<flyvo::Image8> frames;
  std::string error;
};

const Survey& survey() {
  static const Survey s = [] {
    Survey out;
    out.cam = flyvo::synth::defaultCamera();
    const flyvo::synth::Scenario scenario{flyvo::synth::ScenarioKind::kSurvey};
    flyvo::synth::TerrainConfig terrain_config;
    terrain_config.seed = 1;
    auto terrain = flyvo::synth::Terrain::generate(terrain_config);
    if (!terrain) {
      out.error = "terrain: " + terrain.status().toString();
      return out;
    }
    auto renderer = flyvo::synth::Renderer::create(**terrain, out.cam);
    if (!renderer) {
      out.error = "renderer: " + renderer.status().toString();
      return out;
    }
    for (int k = 0; k < kRenderedFrames; ++k) {
      flyvo::Image8 image(out.cam.width, out.cam.height);
      const flyvo::SE3 T_w_c = scenario.T_w_c(static_cast<double>(k) / kRateHz);
      if (flyvo::Status st = (*renderer)->render(T_w_c, flyvo::synth::FrameParams{}, image.view()); !st) {
        out.error = "render frame " + std::to_string(k) + ": " + st.toString();
        return out;
      }
      out.frames.push_back(std::move(image));
    }
    return out;
  }();
  return s;
}

// Counts poses (no storage: the output stage stays allocation-free as on the flyer).
class CountingSink final : public flyvo::output::PoseSink {
 public:
  void onPose(const PoseMsg& pose) override {
    ++poses;
    if (pose.pose_valid) ++valid;
  }
  std::uint64_t poses = 0;
  std::uint64_t valid = 0;
};

struct RunResult {
  flyvo::Status status;
  double wall_s = 0.0;
  std::uint64_t captured = 0, tracked = 0, stale = 0, no_slot = 0, mapper_skipped = 0, valid = 0;
  flyvo::PerfStats latency;
};

RunResult runFlight(const PipelineConfig& config, std::int64_t frames, double pace_hz) {
  RunResult r;
  const Survey& s = survey();
  MemoryCamera memory(&s.frames, frames, kRateHz, kT0Ns);
  std::optional<flyvo::hal::PacedCamera> paced;
  if (pace_hz > 0.0) paced.emplace(memory, pace_hz / kRateHz);
  flyvo::hal::Camera& camera = paced ? static_cast<flyvo::hal::Camera&>(*paced) : memory;
  auto created = Pipeline::create(config, camera, s.cam);
  if (!created) {
    r.status = created.status();
    return r;
  }
  Pipeline& pipe = **created;
  CountingSink sink;
  pipe.addSink(&sink);
  const std::int64_t t0_ns = flyvo::nowNs();
  r.status = pipe.start();
  if (r.status && config.threaded) r.status = pipe.wait();
  r.wall_s = static_cast<double>(flyvo::nowNs() - t0_ns) * 1e-9;
  const flyvo::pipeline::PipelineCounters& c = pipe.counters();
  r.captured = c.frames_captured.load();
  r.tracked = c.frames_processed.load();
  r.stale = c.frames_dropped_stale.load();
  r.no_slot = c.frames_dropped_no_slot.load();
  r.mapper_skipped = c.mapper_jobs_dropped.load();
  r.valid = sink.valid;
  const flyvo::PerfRegistry& perf = pipe.perf();
  for (std::size_t i = 0; i < perf.size(); ++i) {
    if (perf.at(i).name() == "latency") r.latency = perf.at(i).stats();
  }
  return r;
}

bool surveyReady(benchmark::State& state) {
  if (!survey().error.empty()) {
    state.SkipWithError(survey().error.c_str());
    return false;
  }
  return true;
}

void BM_Live70Hz(benchmark::State& state) {
  if (!surveyReady(state)) return;
  PipelineConfig config;
  config.threaded = true;
  config.lossless = false;
  RunResult r;
  for (auto _ : state) {
    r = runFlight(config, kLiveFrames, kRateHz);
    if (!r.status) {
      state.SkipWithError(r.status.toString().c_str());
      return;
    }
  }
  if (r.latency.count == 0) {
    state.SkipWithError("the pipeline recorded no capture-to-pose latency");
    return;
  }
  state.counters["latency_p50_ms"] = 1e-6 * static_cast<double>(r.latency.p50_ns);
  state.counters["latency_p99_ms"] = 1e-6 * static_cast<double>(r.latency.p99_ns);
  state.counters["latency_max_ms"] = 1e-6 * static_cast<double>(r.latency.max_ns);
  state.counters["captured"] = static_cast<double>(r.captured);
  state.counters["tracked"] = static_cast<double>(r.tracked);
  state.counters["dropped_stale"] = static_cast<double>(r.stale);
  state.counters["dropped_no_slot"] = static_cast<double>(r.no_slot);
  state.counters["mapper_skipped"] = static_cast<double>(r.mapper_skipped);
  state.counters["valid_poses"] = static_cast<double>(r.valid);
  state.counters["delivered_hz"] = static_cast<double>(r.captured) / r.wall_s;
}
BENCHMARK(BM_Live70Hz)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void BM_LosslessReplay(benchmark::State& state) {
  if (!surveyReady(state)) return;
  PipelineConfig config;
  config.lossless = true;
  std::vector<double> seq_fps, thr_fps;
  std::uint64_t seq_valid = 0, thr_valid = 0, thr_mapper_skipped = 0;
  for (auto _ : state) {
    for (int round = 0; round < kReplayRounds; ++round) {
      for (const bool threaded : {false, true}) {
        config.threaded = threaded;
        const RunResult r = runFlight(config, kReplayFrames, 0.0);
        if (!r.status || r.tracked != static_cast<std::uint64_t>(kReplayFrames)) {
          const std::string why = r.status ? "lossless run tracked " + std::to_string(r.tracked) + " of " +
                                                 std::to_string(kReplayFrames) + " frames"
                                           : r.status.toString();
          state.SkipWithError(why.c_str());
          return;
        }
        (threaded ? thr_fps : seq_fps).push_back(static_cast<double>(r.tracked) / r.wall_s);
        (threaded ? thr_valid : seq_valid) = r.valid;
        if (threaded) thr_mapper_skipped = std::max(thr_mapper_skipped, r.mapper_skipped);
      }
    }
  }
  const double seq = median(seq_fps), thr = median(thr_fps);
  state.counters["sequential_fps"] = seq;
  state.counters["threaded_fps"] = thr;
  state.counters["threaded_over_sequential"] = thr / seq;
  state.counters["sequential_valid"] = static_cast<double>(seq_valid);
  state.counters["threaded_valid"] = static_cast<double>(thr_valid);
  state.counters["threaded_mapper_skipped"] = static_cast<double>(thr_mapper_skipped);
}
BENCHMARK(BM_LosslessReplay)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
