// End-to-end tests of the flyvo-replay binary on short synthetic renders made here.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "binary_command.h"
#include "files.h"
#include "flyvo/synth/synth.h"

namespace fs = std::filesystem;

namespace {

using flyvo::testsupport::readFile;

struct RunResult {
  int rc = -1;
  std::string out;
  std::string err;
};

RunResult runReplay(const std::string& args, const fs::path& log_dir) {
  fs::create_directories(log_dir);
  const fs::path out = log_dir / "stdout.txt";
  const fs::path err = log_dir / "stderr.txt";
  const std::string cmd = flyvo::testsupport::binaryCommand(FLYVO_REPLAY_EXE) + " " + args + " >\"" + out.string() +
                          "\" 2>\"" + err.string() + "\"";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = readFile(out);
  r.err = readFile(err);
  return r;
}

// A numeric top-level key of metrics.json; NaN when absent.
double jsonNumber(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) return std::nan("");
  return std::stod(m[1].str());
}

int countPoseLines(const fs::path& tum) {
  std::ifstream in(tum);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '#') ++n;
  }
  return n;
}

class ReplayAppTest : public ::testing::Test {
 protected:
  // Renders are kept in the build tree and reused: gtest_discover_tests runs every test in a
  // process of its own, and rendering is the slow part.
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::path(FLYVO_TEST_WORK_DIR) / "replay_app");
    fs::create_directories(*root_);
  }
  static void TearDownTestSuite() { delete root_; }

  // Under a lock: tests that share a render start together under ctest -j, and without it each
  // rendered its own copy (a minute or two of CPU each under qemu).
  static bool ensureRendered(const std::string& name) {
    const fs::path dir = *root_ / name;
    if (fs::exists(dir / "RENDERED")) return true;
    const int lock = ::open((*root_ / (name + ".lock")).c_str(), O_RDWR | O_CREAT, 0644);
    if (lock >= 0) ::flock(lock, LOCK_EX);  // unlocked, a concurrent render only costs time
    const bool ok = renderOnce(name);
    if (lock >= 0) ::close(lock);
    return ok;
  }

  static bool renderOnce(const std::string& name) {
    const fs::path dir = *root_ / name;
    if (fs::exists(dir / "RENDERED")) return true;
    const fs::path tmp = *root_ / (name + ".tmp" + std::to_string(static_cast<long long>(::getpid())));
    fs::remove_all(tmp);
    const flyvo::CameraModel cam =
        name == "pinhole" ? pinhole(flyvo::synth::defaultCamera()) : flyvo::synth::defaultCamera();
    if (!render(tmp, cam, name == "radtan_long" ? 2.5 : 1.0)) return false;
    std::ofstream(tmp / "RENDERED") << "done\n";
    std::error_code ec;
    fs::rename(tmp, dir, ec);  // a concurrent test may have won the race: use its render
    if (ec) fs::remove_all(tmp, ec);
    return fs::exists(dir / "RENDERED");
  }

  static flyvo::CameraModel pinhole(flyvo::CameraModel cam) {
    cam.distortion = flyvo::DistortionModel::kNone;
    cam.d = {};
    return cam;
  }

  static bool render(const fs::path& dir, const flyvo::CameraModel& cam, double duration_s) {
    flyvo::synth::SequenceConfig sc;
    sc.scenario = flyvo::synth::ScenarioKind::kSurvey;
    sc.seed = 1;
    sc.duration_s = duration_s;
    sc.write_depth = true;
    sc.threads = 2;
    sc.camera = cam;
    auto r = flyvo::synth::writeSequence(sc, dir.string());
    if (!r) std::fprintf(stderr, "render %s: %s\n", dir.string().c_str(), r.status().toString().c_str());
    return r.isOk();
  }

  // resample: the run resamples the images to pinhole (--config with tracker.resample_to_pinhole),
  // else it tracks on the raw images (the default).
  void checkGroundTruthDepthRun(const std::string& name, bool distorted, bool resample = false) {
    ASSERT_TRUE(ensureRendered(name));
    const std::string tag = name + (resample ? "_resampled" : "");
    const fs::path out = *root_ / ("out_" + tag);
    std::string config;
    if (resample) {
      const fs::path cfg = *root_ / "resampled.yaml";
      std::ofstream(cfg) << "tracker:\n  resample_to_pinhole: true\n";
      config = " --config \"" + cfg.string() + "\"";
    }
    const RunResult r = runReplay("--dataset \"" + (*root_ / name).string() + "\" --depth-source groundtruth --out \"" +
                                      out.string() + "\"" + config,
                                  *root_ / ("log_" + tag));
    ASSERT_EQ(r.rc, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("NOT monocular"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("ATE RMSE"), std::string::npos) << r.out;
    for (const char* f : {"trajectory.tum", "metrics.json", "errors.csv", "trajectory.png"}) {
      EXPECT_TRUE(fs::exists(out / f) && fs::file_size(out / f) > 0) << f;
    }
    const std::string json = readFile(out / "metrics.json");
    EXPECT_NE(json.find("\"depth_source\": \"groundtruth\""), std::string::npos) << json;
    EXPECT_NE(json.find("\"monocular\": false"), std::string::npos);
    EXPECT_NE(json.find(distorted ? "\"camera_model\": \"radial-tangential\"" : "\"camera_model\": \"none\""),
              std::string::npos)
        << json;
    EXPECT_NE(json.find(distorted && resample ? "\"images_undistorted\": true" : "\"images_undistorted\": false"),
              std::string::npos);
    const double frames = jsonNumber(json, "frames");
    const double tracked = jsonNumber(json, "tracked_frames");
    EXPECT_EQ(frames, 70.0);
    EXPECT_EQ(tracked, frames) << "every frame should track with ground-truth depth";
    EXPECT_EQ(countPoseLines(out / "trajectory.tum"), static_cast<int>(tracked));
    for (const char* k : {"tracking_ms_p50", "tracking_ms_p99", "fps"}) EXPECT_GT(jsonNumber(json, k), 0.0) << k;
    EXPECT_LE(jsonNumber(json, "tracking_ms_p50"), jsonNumber(json, "tracking_ms_p99"));
    const double ate_pct = jsonNumber(json, "ate_percent_of_path");
    const double scale = jsonNumber(json, "scale");
    std::printf("%s: ATE %.4f m = %.2f %% of %.3f m path, sim3 scale %.4f\n", tag.c_str(),
                jsonNumber(json, "ate_rmse_m"), ate_pct, jsonNumber(json, "path_length_m"), scale);
    // Ground-truth depth makes the map metric: the trajectory must be close in shape and scale
    // (the design's bar for ATE is 0.5 % of the path; this run gets about 0.05 %).
    EXPECT_LT(ate_pct, 0.5);
    EXPECT_NEAR(scale, 1.0, 0.01);
    // A metric run is also scored without a scale: SE(3) can only fit worse than Sim(3).
    EXPECT_NE(r.out.find("SE(3)-aligned"), std::string::npos) << r.out;
    EXPECT_LT(jsonNumber(json, "ate_se3_percent_of_path"), 0.5);
    EXPECT_GE(jsonNumber(json, "ate_se3_rmse_m"), jsonNumber(json, "ate_rmse_m") - 1e-9);
    EXPECT_GT(jsonNumber(json, "ate_se2_rmse_m"), 0.0);
  }

  static fs::path* root_;
};
fs::path* ReplayAppTest::root_ = nullptr;

TEST_F(ReplayAppTest, GroundTruthDepthPinhole) { checkGroundTruthDepthRun("pinhole", false); }

TEST_F(ReplayAppTest, GroundTruthDepthDistortedRadtan) { checkGroundTruthDepthRun("radtan", true); }

TEST_F(ReplayAppTest, GroundTruthDepthDistortedRadtanResampledToPinhole) {
  checkGroundTruthDepthRun("radtan", true, true);
}

// One second of survey is too little motion for the two-view initialiser: the run must say
// so and produce no poses rather than invent them.
TEST_F(ReplayAppTest, MonocularShortRunSaysNotInitialisedAndFakesNothing) {
  ASSERT_TRUE(ensureRendered("pinhole"));
  const fs::path out = *root_ / "out_mono_short";
  const RunResult r = runReplay("--dataset \"" + (*root_ / "pinhole").string() + "\" --out \"" + out.string() + "\"",
                                *root_ / "log_mono_short");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("did not initialise"), std::string::npos) << r.out;
  const std::string json = readFile(out / "metrics.json");
  EXPECT_EQ(jsonNumber(json, "tracked_frames"), 0.0);
  EXPECT_EQ(jsonNumber(json, "frames"), 70.0);
  EXPECT_NE(json.find("\"depth_source\": \"none\""), std::string::npos);
  EXPECT_NE(json.find("\"initialised\": false"), std::string::npos);
  EXPECT_NE(json.find("\"final_state\": \"initialising\""), std::string::npos);
  EXPECT_NE(json.find("\"evaluated\": false"), std::string::npos);
  EXPECT_EQ(countPoseLines(out / "trajectory.tum"), 0);
}

// --first-frame and --frame-stride choose the frames replayed; a start past the end is named.
TEST_F(ReplayAppTest, FirstFrameAndStrideChooseTheFrames) {
  ASSERT_TRUE(ensureRendered("pinhole"));
  const std::string dataset = "--dataset \"" + (*root_ / "pinhole").string() + "\"";
  const fs::path out = *root_ / "out_stride";
  RunResult r =
      runReplay(dataset + " --first-frame 10 --frame-stride 3 --out \"" + out.string() + "\"", *root_ / "log_stride");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(jsonNumber(readFile(out / "metrics.json"), "frames"), 20.0);  // 10, 13, ..., 67 of 70
  r = runReplay(dataset + " --first-frame 70 --out \"" + (*root_ / "out_first").string() + "\"", *root_ / "log_first");
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("--first-frame 70: the dataset has 70 frames"), std::string::npos) << r.err;
}

// The real monocular path on the default (radtan) camera: two-view initialisation, then
// tracking with depth-filter points on new keyframes. Scale is arbitrary, so only the Sim(3)-aligned shape is checked.
TEST_F(ReplayAppTest, MonocularInitialisesAndTracksRadtan) {
  ASSERT_TRUE(ensureRendered("radtan_long"));
  const fs::path out = *root_ / "out_mono_long";
  const RunResult r =
      runReplay("--dataset \"" + (*root_ / "radtan_long").string() + "\" --out \"" + out.string() + "\"",
                *root_ / "log_mono_long");
  ASSERT_EQ(r.rc, 0) << r.err;
  // Frames are named by the dataset's 0-based index and the image's name: line N of data.csv.
  std::smatch init;
  ASSERT_TRUE(std::regex_search(r.err, init, std::regex("initialised at frame ([0-9]+) \\(([^)]+)\\): "))) << r.err;
  std::ifstream csv(*root_ / "radtan_long" / "mav0" / "cam0" / "data.csv");
  std::vector<std::string> names;
  for (std::string line; std::getline(csv, line);) {
    if (!line.empty() && line[0] != '#') names.push_back(line.substr(line.find(',') + 1));
  }
  const auto init_frame = static_cast<std::size_t>(std::stoul(init[1].str()));
  ASSERT_LT(init_frame, names.size());
  EXPECT_EQ(names[init_frame], init[2].str()) << r.err;
  const std::string json = readFile(out / "metrics.json");
  EXPECT_NE(json.find("\"initialised\": true"), std::string::npos) << json;
  EXPECT_EQ(jsonNumber(json, "skipped_frames"), 0.0);
  EXPECT_EQ(jsonNumber(json, "dropped_frames"), 0.0);
  EXPECT_NE(json.find("\"monocular\": true"), std::string::npos);
  EXPECT_NE(json.find("\"evaluated\": true"), std::string::npos);
  const double tracked = jsonNumber(json, "tracked_frames");
  EXPECT_GE(tracked, 50.0);
  EXPECT_EQ(jsonNumber(json, "lost_events"), 0.0);
  EXPECT_NE(json.find("\"depth_filter\": true"), std::string::npos);
  EXPECT_EQ(countPoseLines(out / "trajectory.tum"), static_cast<int>(tracked));
  const double ate_pct = jsonNumber(json, "ate_percent_of_path");
  std::printf("mono radtan: %g tracked of %g, ATE %.2f %% of %.3f m, sim3 scale %.3f\n", tracked,
              jsonNumber(json, "frames"), ate_pct, jsonNumber(json, "path_length_m"), jsonNumber(json, "scale"));
  EXPECT_LT(ate_pct, 1.0);
}

TEST_F(ReplayAppTest, MissingDatasetIsAClearError) {
  const fs::path missing = *root_ / "no_such_dataset";
  const RunResult r =
      runReplay("--dataset \"" + missing.string() + "\" --out \"" + (*root_ / "out_missing").string() + "\"",
                *root_ / "log_missing");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(*root_ / "out_missing" / "trajectory.tum"));
}

TEST_F(ReplayAppTest, GroundTruthDepthWithoutDepthMapsNamesTheFile) {
  ASSERT_TRUE(ensureRendered("pinhole"));
  // A dataset with the camera but no depth0: link the rendered cam0 into a new root.
  const fs::path bare = *root_ / "bare";
  fs::remove_all(bare);
  fs::create_directories(bare / "mav0");
  fs::create_directory_symlink(*root_ / "pinhole" / "mav0" / "cam0", bare / "mav0" / "cam0");
  const RunResult r = runReplay(
      "--dataset \"" + bare.string() + "\" --depth-source groundtruth --out \"" + (*root_ / "out_bare").string() + "\"",
      *root_ / "log_bare");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("depth0"), std::string::npos) << r.err;
}

TEST_F(ReplayAppTest, BadOptionsAreNamed) {
  RunResult r = runReplay("--dataset x --out y --depth-source magic", *root_ / "log_opt1");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("--depth-source 'magic'"), std::string::npos) << r.err;
  r = runReplay("--dataset x --out y --max-frames -3", *root_ / "log_opt2");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("--max-frames"), std::string::npos) << r.err;
  r = runReplay("--dataset x --out y --frame-stride 0", *root_ / "log_opt_stride");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("--frame-stride '0': expected a positive integer"), std::string::npos) << r.err;
  r = runReplay("--dataset x --out y --first-frame -1", *root_ / "log_opt_first");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("--first-frame '-1': expected a non-negative integer"), std::string::npos) << r.err;
  // The YAML file flyvo reads, with its messages.
  const fs::path cfg = *root_ / "bad.yaml";
  fs::create_directories(*root_);
  std::ofstream(cfg) << "# comment\ntracker:\n  min_inliers: 40\n  no_such_key: 3\n";
  r = runReplay("--dataset x --out y --config \"" + cfg.string() + "\"", *root_ / "log_opt3");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("bad.yaml:4:3: tracker.no_such_key: unknown key"), std::string::npos) << r.err;
  const fs::path old = *root_ / "old.cfg";
  std::ofstream(old) << "min_inliers 40\nmax_features 100\n";
  r = runReplay("--dataset x --out y --config \"" + old.string() + "\"", *root_ / "log_opt4");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("'key value' lines no longer"), std::string::npos) << r.err;
}

}  // namespace
