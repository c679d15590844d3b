// The frame rate flyvo-capture records from Aravis's GigE Vision simulator (over UDP, inside
// this process's own network namespace) when asked for 70 Hz: the camera timestamps of the
// EuRoC folder it writes, as tests/hal_aravis/test_capture_roundtrip.cpp records it. The median
// spacing stands for the camera's rate (a frame the recorder missed on a loaded machine leaves
// one double gap); the mean and the longest gap show the misses.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "flyvo/io/text_parse.h"
#include "gv_simulator.h"
#include "tool_run.h"

namespace flyvo::hal {
namespace {

std::string g_namespace_error;
const bool g_in_namespace = flyvo::testsupport::enterPrivateNetwork(&g_namespace_error);

// Camera timestamps of the recording's data.csv, in order; empty when it cannot be read.
std::vector<std::int64_t> recordedTimes(const std::string& rec) {
  std::vector<std::int64_t> t_ns;
  auto csv = io::readTextFile(rec + "/mav0/cam0/data.csv");
  if (!csv.isOk()) return t_ns;
  for (const auto& line : csv->data) {
    std::int64_t t = 0;
    if (io::parseInt64(line.text.substr(0, line.text.find(',')), &t)) t_ns.push_back(t);
  }
  return t_ns;
}

void BM_CaptureToolRate70Hz(benchmark::State& state) {
  if (!g_in_namespace) {
    state.SkipWithError(("no private network namespace: " + g_namespace_error).c_str());
    return;
  }
  const auto frames = static_cast<int>(state.range(0));
  flyvo::testsupport::GvSimulator sim;
  if (!sim.start() || !flyvo::testsupport::GvSimulator::waitForGvcpPort(std::chrono::seconds(10))) {
    state.SkipWithError("cannot start arv-fake-gv-camera-0.8 (package aravis-tools)");
    return;
  }
  const std::string rec =
      (std::filesystem::temp_directory_path() / ("flyvo_bench_capture_" + std::to_string(::getpid()))).string();
  std::vector<std::int64_t> t_ns;
  for (auto _ : state) {
    std::filesystem::remove_all(rec);
    const std::string args = std::string("record --backend aravis --device ") +
                             flyvo::testsupport::kGvSimulatorAddress + " --out '" + rec + "' --uncalibrated --frames " +
                             std::to_string(frames) + " --width 752 --height 480 --fps 70 --exposure-us 8000";
    testsupport::ToolRun cap;
    for (int attempt = 0; attempt < 5 && cap.rc != 0; ++attempt) {
      cap = testsupport::runCommand("'" FLYVO_CAPTURE_BIN "' " + args);
    }
    if (cap.rc != 0) {
      state.SkipWithError(("flyvo-capture failed: " + cap.output).c_str());
      return;
    }
    t_ns = recordedTimes(rec);
  }
  std::filesystem::remove_all(rec);
  if (t_ns.size() < 2) {
    state.SkipWithError("the recording holds fewer than two frames");
    return;
  }
  std::vector<std::int64_t> spacing;
  for (std::size_t i = 1; i < t_ns.size(); ++i) spacing.push_back(t_ns[i] - t_ns[i - 1]);
  const auto mid = spacing.begin() + static_cast<std::ptrdiff_t>(spacing.size() / 2);
  std::nth_element(spacing.begin(), mid, spacing.end());
  state.counters["frames"] = static_cast<double>(t_ns.size());
  state.counters["median_hz"] = 1e9 / static_cast<double>(*mid);
  state.counters["mean_hz"] =
      1e9 * static_cast<double>(t_ns.size() - 1) / static_cast<double>(t_ns.back() - t_ns.front());
  state.counters["max_gap_ms"] = static_cast<double>(*std::max_element(spacing.begin(), spacing.end())) * 1e-6;
  state.SetLabel("flyvo-capture record, 752x480 Mono8 asked for at 70 Hz");
}
BENCHMARK(BM_CaptureToolRate70Hz)->Arg(120)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace flyvo::hal

BENCHMARK_MAIN();
