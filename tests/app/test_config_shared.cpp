// flyvo and flyvo-replay read one YAML file: each prints its effective configuration
// (--print-config), and every key both print has the same value in both.

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "binary_command.h"

namespace {

namespace fs = std::filesystem;

struct RunResult {
  int rc = -1;
  std::string out;
};

RunResult run(const char* exe, const std::string& args, const fs::path& out) {
  const std::string cmd = flyvo::testsupport::binaryCommand(exe) + " " + args + " >" +
                          flyvo::testsupport::shellQuote(out.string()) + " 2>&1";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  std::stringstream ss;
  ss << in.rdbuf();
  r.out = ss.str();
  return r;
}

// The printed YAML as full key path -> value text (comments and the header dropped).
std::map<std::string, std::string> flatten(const std::string& yaml) {
  std::map<std::string, std::string> keys;
  std::vector<std::string> sections;
  std::istringstream in(yaml);
  for (std::string line; std::getline(in, line);) {
    const std::size_t indent = line.find_first_not_of(' ');
    if (indent == std::string::npos || line[indent] == '#') continue;
    const std::size_t colon = line.find(':', indent);
    if (colon == std::string::npos) continue;
    sections.resize(indent / 2);
    const std::string name = line.substr(indent, colon - indent);
    std::string value = line.substr(colon + 1);
    if (const std::size_t hash = value.find("  #"); hash != std::string::npos) value.resize(hash);
    value.erase(0, value.find_first_not_of(' '));
    if (value.empty()) {
      sections.push_back(name);
      continue;
    }
    std::string key;
    for (const std::string& s : sections) key += s + ".";
    keys[key + name] = value;
  }
  return keys;
}

TEST(ConfigShared, FlyvoAndReplayReportTheSameEffectiveValues) {
  const fs::path dir = fs::temp_directory_path() / ("flyvo_config_shared_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "voc.bin") << "the configs only check that the file exists\n";
  // Every section, each with values away from the defaults; camera and outputs are flyvo's only.
  std::ofstream(dir / "shared.yaml") << R"(
camera: {backend: synth, scenario: orbit, seed: 3}
pipeline: {threaded: false}
odometry: {lost_reinit_frames: 12, lost_reinit_frames_with_reloc: 600}
relocalisation: {vocabulary: voc.bin, top_k: 7, refine_matches: false, min_inliers: 25, ratio_test: 0.75}
tracker:
  min_inliers: 41
  resample_to_pinhole: true
  align: {robust_scale: 2.75, max_level: 3}
  depth_filter: {capacity: 1500, convergence_ratio: 150}
initializer: {min_tracks: 60, homography_ratio: 0.5, prefer_facing_plane: false}
threads:
  tracker: {cpu: 1}
outputs:
  mavlink: {enabled: true, port: 14600}
)";
  const std::string config = "--config " + flyvo::testsupport::shellQuote((dir / "shared.yaml").string());
  const RunResult flyvo = run(FLYVO_EXE, config + " --print-config", dir / "flyvo.txt");
  ASSERT_EQ(flyvo.rc, 0) << flyvo.out;
  const RunResult replay = run(FLYVO_REPLAY_EXE, config + " --print-config", dir / "replay.txt");
  ASSERT_EQ(replay.rc, 0) << replay.out;
  const std::map<std::string, std::string> a = flatten(flyvo.out);
  const std::map<std::string, std::string> b = flatten(replay.out);

  // The replay prints the sections it uses, every key of them: far more than the file sets.
  EXPECT_GT(b.size(), 90u) << replay.out;
  for (const auto& [key, value] : std::map<std::string, std::string>{{"odometry.lost_reinit_frames", "12"},
                                                                     {"relocalisation.top_k", "7"},
                                                                     {"relocalisation.refine_matches", "false"},
                                                                     {"relocalisation.ratio_test", "0.75"},
                                                                     {"tracker.min_inliers", "41"},
                                                                     {"tracker.resample_to_pinhole", "true"},
                                                                     {"tracker.align.robust_scale", "2.75"},
                                                                     {"tracker.depth_filter.capacity", "1500"},
                                                                     {"initializer.min_tracks", "60"},
                                                                     {"initializer.prefer_facing_plane", "false"}}) {
    ASSERT_TRUE(b.count(key)) << key << "\n" << replay.out;
    EXPECT_EQ(b.at(key), value) << key;
  }
  EXPECT_NE(b.at("relocalisation.vocabulary").find("voc.bin"), std::string::npos);
  // flyvo's own sections are not the replay's.
  EXPECT_TRUE(a.count("camera.scenario") && a.count("outputs.mavlink.port") && a.count("threads.tracker.cpu"));
  EXPECT_FALSE(b.count("camera.scenario") || b.count("outputs.mavlink.port") || b.count("threads.tracker.cpu"));
  // Every key the replay reports, flyvo reports with the same value.
  for (const auto& [key, value] : b) {
    ASSERT_TRUE(a.count(key)) << key << " is printed by flyvo-replay only";
    EXPECT_EQ(a.at(key), value) << key;
  }
  fs::remove_all(dir);
}

}  // namespace
