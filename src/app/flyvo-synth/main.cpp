// flyvo-synth: renders a synthetic Mars-analogue flight into an EuRoC/ASL folder.

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <string>
#include <string_view>

#include "cli.h"
#include "flyvo/synth/synth.h"

namespace {

constexpr const char* kUsage =
    "usage: flyvo-synth --scenario NAME --out DIR [options]\n"
    "  --scenario NAME       hover | survey | orbit | aggressive | revisit | rover | rover_team | loop\n"
    "                        (rover_team: two rovers, written to DIR/rover0 and DIR/rover1)\n"
    "  --out DIR             output folder (EuRoC/ASL layout, created if missing)\n"
    "  --seed N              terrain and noise seed (default 1)\n"
    "  --duration S          seconds (default: the scenario's, survey 64 s)\n"
    "  --rate HZ             frame rate (default 70)\n"
    "  --noise S             Gaussian read noise sigma in grey levels, plus shot noise (default 0)\n"
    "  --blur                motion blur over the exposure (--exposure, default 0.004 s)\n"
    "  --exposure S          exposure time for --blur\n"
    "  --blur-samples N      sub-frames averaged for --blur (default 5)\n"
    "  --drop-every N        drop every N-th frame (N >= 2)\n"
    "  --exposure-steps L    brightness steps, t_s:gain[,t_s:gain...], e.g. 2:1.5,4:0.7\n"
    "  --depth               also write z-depth maps (mav0/depth0, 16-bit PNG in mm)\n"
    "  --deck                rovers: a low-contrast deck instead of soil and stones\n"
    "  --threads N           render threads (default: all cores)\n"
    "  --png-compression N   0..9 (default 1)\n";

int fail(const std::string& message) { return flyvo::app::fail("flyvo-synth", message); }

bool parseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (*end != '\0' || errno != 0 || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool parseInt(const std::string& s, long long* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (*end != '\0' || errno != 0) return false;
  *out = v;
  return true;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  using namespace flyvo::synth;
  SequenceConfig config;
  std::string out;
  bool have_scenario = false;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (flyvo::app::isHelp(arg)) return flyvo::app::printUsage(kUsage);
    static constexpr std::string_view kValued[] = {
        "--scenario", "--out",          "--seed",       "--duration",       "--rate",    "--noise",
        "--exposure", "--blur-samples", "--drop-every", "--exposure-steps", "--threads", "--png-compression"};
    const bool takes_value = std::find(std::begin(kValued), std::end(kValued), arg) != std::end(kValued);
    if (!takes_value && arg != "--blur" && arg != "--depth" && arg != "--deck") {
      return fail("unknown argument '" + std::string(arg) + "'\n" + kUsage);
    }
    std::string value;
    if (takes_value) {
      if (i + 1 >= argc) return fail(std::string(arg) + ": missing value\n" + kUsage);
      value = argv[++i];
    }
    double d = 0.0;
    long long n = 0;
    if (arg == "--scenario") {
      auto k = parseScenario(value);
      if (!k) return fail("--scenario: " + k.status().message());
      config.scenario = *k;
      have_scenario = true;
    } else if (arg == "--out") {
      out = value;
    } else if (arg == "--seed") {
      if (!parseInt(value, &n) || n < 0) return fail("--seed '" + value + "': expected a non-negative integer");
      config.seed = static_cast<std::uint64_t>(n);
    } else if (arg == "--duration") {
      if (!parseDouble(value, &d)) return fail("--duration '" + value + "': not a number");
      if (d <= 0.0) return fail("--duration " + value + ": must be > 0 seconds");
      config.duration_s = d;
    } else if (arg == "--rate") {
      if (!parseDouble(value, &d) || d <= 0.0) return fail("--rate '" + value + "': expected a positive number (Hz)");
      config.rate_hz = d;
    } else if (arg == "--noise") {
      if (!parseDouble(value, &d) || d < 0.0)
        return fail("--noise '" + value + "': expected a sigma >= 0 (grey levels)");
      config.read_noise_dn = d;
    } else if (arg == "--blur") {
      config.motion_blur = true;
    } else if (arg == "--exposure") {
      if (!parseDouble(value, &d) || d <= 0.0) return fail("--exposure '" + value + "': expected seconds > 0");
      config.exposure_s = d;
    } else if (arg == "--blur-samples") {
      if (!parseInt(value, &n)) return fail("--blur-samples '" + value + "': not an integer");
      config.blur_samples = static_cast<int>(n);
    } else if (arg == "--drop-every") {
      if (!parseInt(value, &n) || n < 2) return fail("--drop-every '" + value + "': expected an integer >= 2");
      config.drop_every = static_cast<int>(n);
    } else if (arg == "--exposure-steps") {
      auto steps = parseExposureSteps(value);
      if (!steps) return fail("--exposure-steps: " + steps.status().message());
      config.exposure_steps = std::move(*steps);
    } else if (arg == "--depth") {
      config.write_depth = true;
    } else if (arg == "--deck") {
      config.deck = true;
    } else if (arg == "--threads") {
      if (!parseInt(value, &n) || n < 0 || n > 256) return fail("--threads '" + value + "': expected 0..256");
      config.threads = static_cast<int>(n);
    } else if (arg == "--png-compression") {
      if (!parseInt(value, &n) || n < 0 || n > 9) return fail("--png-compression '" + value + "': expected 0..9");
      config.png_compression = static_cast<int>(n);
    } else {
      return fail("unknown argument '" + std::string(arg) + "'\n" + kUsage);
    }
  }
  if (!have_scenario) return fail(std::string("--scenario is required\n") + kUsage);
  if (out.empty()) return fail(std::string("--out is required\n") + kUsage);
  if (flyvo::Status s = config.validate(); !s) return fail(s.message());

  std::printf("flyvo-synth: scenario %s, seed %llu, %.3f s at %.3f Hz -> %s\n", scenarioName(config.scenario),
              static_cast<unsigned long long>(config.seed), config.effectiveDurationS(), config.rate_hz, out.c_str());
  std::fflush(stdout);
  auto stats = writeSequence(config, out);
  if (!stats) return fail(stats.status().toString());
  const double total = stats->terrain_s + stats->render_s;
  std::printf(
      "flyvo-synth: %lld frames written (%lld dropped) in %.2f s (terrain %.2f s, render+write %.2f s, "
      "%.2f ms/frame)\n",
      static_cast<long long>(stats->frames_written), static_cast<long long>(stats->frames_dropped), total,
      stats->terrain_s, stats->render_s,
      stats->frames_written > 0 ? 1e3 * stats->render_s / static_cast<double>(stats->frames_written) : 0.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return flyvo::app::runMain("flyvo-synth", argc, argv, runTool); }
