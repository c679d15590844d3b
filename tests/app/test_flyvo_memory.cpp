// The memory budget `flyvo --print-config` prints against what the binary really holds: a
// rendered survey replayed at 70 Hz with relocalisation, at the default capacities and with the
// capacity-sized pools grown (more relocalisation keyframes, seeds and map points). The growth
// of the printed total must be the growth of the peak resident memory (the kernel's ru_maxrss of
// the child) within 20 %: what no capacity sets (the binary and its libraries, thread stacks,
// OpenCV's scratch, the vocabulary file while it loads) is the same in both runs and cancels.
// Both runs' absolute figures are printed beside the baseline of `flyvo --help` (code and
// libraries loaded, nothing configured). Skipped under emulation and the sanitizers, whose own
// memory is in the child's figure.

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "binary_command.h"
#include "flyvo_process.h"
#include "hang_guard.h"

namespace flyvo::app {
namespace {

using testsupport::Clock;
using testsupport::FlyvoProcess;
using testsupport::hangGuard;

class FlyvoMemory : public testsupport::FlyvoTest {
 protected:
  // Runs flyvo with `args` to its end; its peak resident memory in KiB, or -1.
  long peakOf(const std::vector<std::string>& args) {
    FlyvoProcess p;
    if (!p.start(args, dir_ / "stdout.txt", dir_ / "stderr.txt")) return -1;
    const int status = p.wait(Clock::now() + hangGuard(std::chrono::seconds(120)));
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1;
    return p.peakRssKib();
  }
};

TEST_F(FlyvoMemory, PrintedBudgetMatchesThePeakResidentMemoryOfASurveyReplay) {
#if defined(FLYVO_UNDER_EMULATION) || defined(FLYVO_SANITIZED)
  GTEST_SKIP() << "the emulator's or the sanitizer's own memory is in the child's figure";
#endif
  // Rendered by flyvo-synth, not in this process: a child's peak counts the memory of the
  // process it was spawned from.
  const std::string render = testsupport::binaryCommand(FLYVO_SYNTH_EXE) + " --scenario survey --duration 2 --out " +
                             testsupport::shellQuote((dir_ / "survey").string()) + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(render.c_str()), 0) << render;
  const std::string common = "camera: {backend: replay, dataset: " + (dir_ / "survey").string() +
                             ", paced: true}\n"
                             "initializer: {height_above_ground_m: 7.5}\n";
  const std::string vocabulary = "vocabulary: " FLYVO_VOCAB_FILE;
  const std::string defaults = write("defaults.yaml", common + "relocalisation: {" + vocabulary + "}\n");
  const std::string grown = write("grown.yaml", common + "relocalisation: {" + vocabulary +
                                                    ", max_keyframes: 600}\n"
                                                    "tracker:\n"
                                                    "  map: {max_points: 40000}\n"
                                                    "  depth_filter: {capacity: 8000}\n");
  const long baseline_kib = peakOf({"--help"});
  ASSERT_GT(baseline_kib, 0) << out() << err();
  const double kib_per_mib = 1024.0;
  struct Run {
    double printed_mib = 0.0;
    double peak_mib = 0.0;
  };
  const auto measure = [&](const std::string& config, Run* run) {
    ASSERT_GT(peakOf({"--print-config", "--config", config}), 0) << out() << err();
    const std::string printed = out();
    const auto at = printed.find("#   total ");
    ASSERT_NE(at, std::string::npos) << printed;
    ASSERT_EQ(std::sscanf(printed.c_str() + at, "#   total %lf", &run->printed_mib), 1) << printed;
    const long peak_kib = peakOf({"--config", config});
    ASSERT_GT(peak_kib, 0) << out() << err();
    ASSERT_NE(out().find("pipeline: "), std::string::npos) << out();
    run->peak_mib = static_cast<double>(peak_kib) / kib_per_mib;
    std::printf("%s: printed %.1f MiB, peak %.1f MiB (%.1f MiB above the baseline of %.1f MiB)\n", config.c_str(),
                run->printed_mib, run->peak_mib, run->peak_mib - static_cast<double>(baseline_kib) / kib_per_mib,
                static_cast<double>(baseline_kib) / kib_per_mib);
  };
  Run small, large;
  ASSERT_NO_FATAL_FAILURE(measure(defaults, &small));
  ASSERT_NO_FATAL_FAILURE(measure(grown, &large));
  const double printed_growth = large.printed_mib - small.printed_mib;
  ASSERT_GT(printed_growth, 20.0);
  EXPECT_NEAR(large.peak_mib - small.peak_mib, printed_growth, 0.2 * printed_growth);
}

}  // namespace
}  // namespace flyvo::app
