// The capture round trip with the real binaries: flyvo-capture records Aravis's GigE Vision
// simulator (over UDP, inside this process's own network namespace) into an EuRoC folder, and
// flyvo-replay reads that folder back. The simulator's ramp is not trackable terrain, so the
// replay is checked for loading every frame, not for poses.
#include <gtest/gtest.h>

#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/camera/calibration.h"
#include "flyvo/io/text_parse.h"
#include "gv_simulator.h"
#include "hang_guard.h"
#include "temp_dir.h"
#include "tool_run.h"

namespace flyvo::hal {
namespace {

// Set before main(), before any thread exists.
std::string enterNetworkOrSayWhy() {
  std::string error;
  return flyvo::testsupport::enterPrivateNetwork(&error) ? std::string() : error;
}
const std::string g_namespace_error = enterNetworkOrSayWhy();

using testsupport::ToolRun;

ToolRun runTool(const std::string& binary, const std::string& args) {
  return testsupport::runCommand("'" + binary + "' " + args);
}

// The integer after `"key":` in a flat JSON object, or -1.
long long jsonInt(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const auto pos = json.find(k);
  if (pos == std::string::npos) return -1;
  std::size_t begin = pos + k.size();
  while (begin < json.size() && json[begin] == ' ') ++begin;
  std::size_t end = begin;
  while (end < json.size() && (std::isdigit(static_cast<unsigned char>(json[end])) || json[end] == '-')) ++end;
  std::int64_t v = -1;
  if (!io::parseInt64(json.substr(begin, end - begin), &v)) return -1;
  return v;
}

TEST(HalCaptureRoundTrip, CaptureFromTheGigESimulatorThenReplayReadsEveryFrame) {
  if (!g_namespace_error.empty()) GTEST_SKIP() << "no private network namespace: " << g_namespace_error;
  flyvo::testsupport::GvSimulator sim;
  ASSERT_TRUE(sim.start()) << "cannot start " << flyvo::testsupport::kGvSimulator << " (package aravis-tools)";
  ASSERT_TRUE(flyvo::testsupport::GvSimulator::waitForGvcpPort(flyvo::testsupport::hangGuard(std::chrono::seconds(10))))
      << "the simulator never bound its GVCP port";

  constexpr int kFrames = 120;
  const std::string rec = flyvo::testsupport::scratchPath("flyvo_roundtrip_rec").string();
  // The simulator's ramp scales with exposure: a short one gives black frames.
  const std::string capture_args =
      std::string("record --backend aravis --device ") + flyvo::testsupport::kGvSimulatorAddress + " --out '" + rec +
      "' --uncalibrated --frames " + std::to_string(kFrames) + " --width 752 --height 480 --fps 70 --exposure-us 8000";
  // The simulator may take a moment to answer discovery after its start.
  ToolRun cap;
  for (int attempt = 0; attempt < 5; ++attempt) {
    cap = runTool(FLYVO_CAPTURE_BIN, capture_args);
    if (cap.rc == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  ASSERT_EQ(cap.rc, 0) << cap.output;
  EXPECT_NE(cap.output.find("recorded " + std::to_string(kFrames) + " frames"), std::string::npos) << cap.output;
  sim.stop();

  // The folder: one row and one 752x480 8-bit PNG per frame, timestamps strictly increasing
  // (the rate they reach is measured by bench/hal/bench_capture_rate.cpp).
  auto csv = io::readTextFile(rec + "/mav0/cam0/data.csv");
  ASSERT_TRUE(csv.isOk()) << csv.status().toString();
  ASSERT_EQ(csv->data.size(), static_cast<std::size_t>(kFrames));
  std::vector<std::int64_t> t_ns;
  for (const auto& line : csv->data) {
    const auto comma = line.text.find(',');
    ASSERT_NE(comma, std::string::npos) << line.text;
    std::int64_t t = 0;
    ASSERT_TRUE(io::parseInt64(line.text.substr(0, comma), &t)) << line.text;
    if (!t_ns.empty()) {
      ASSERT_GT(t, t_ns.back()) << "timestamps must increase: line " << line.number;
    }
    t_ns.push_back(t);
    const cv::Mat im = cv::imread(rec + "/mav0/cam0/data/" + line.text.substr(comma + 1), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(im.empty()) << line.text;
    ASSERT_EQ(im.cols, 752);
    ASSERT_EQ(im.rows, 480);
    ASSERT_EQ(im.type(), CV_8UC1);
  }
  auto calib = loadEurocSensorYaml(rec + "/mav0/cam0/sensor.yaml");
  ASSERT_TRUE(calib.isOk()) << calib.status().toString();
  EXPECT_EQ(calib->camera.width, 752);
  EXPECT_EQ(calib->camera.height, 480);

  // flyvo-replay loads the recording as an EuRoC folder and replays every frame.
  const std::string out = flyvo::testsupport::scratchPath("flyvo_roundtrip_replay").string();
  const ToolRun rep = runTool(FLYVO_REPLAY_BIN, "--dataset '" + rec + "' --out '" + out + "'");
  ASSERT_EQ(rep.rc, 0) << rep.output;
  EXPECT_NE(rep.output.find("flyvo-replay: " + std::to_string(kFrames) + " frames"), std::string::npos) << rep.output;
  EXPECT_EQ(rep.output.find("flyvo-replay: skipped:"), std::string::npos) << rep.output;
  std::ifstream json_file(out + "/metrics.json");
  ASSERT_TRUE(json_file) << out << "/metrics.json";
  std::stringstream json;
  json << json_file.rdbuf();
  EXPECT_EQ(jsonInt(json.str(), "frames"), kFrames) << json.str();
}

}  // namespace
}  // namespace flyvo::hal
