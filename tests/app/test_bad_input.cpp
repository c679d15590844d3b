// The binaries fed bad input as a user would: each case ends with one clear message naming the
// path (or key) and what was wrong, exit code 2, and never an abort:
//  - a folder where a file is expected (vocabulary, configuration);
//  - sizes in a configuration over their stated budget, refused before anything is allocated;
//  - a key given twice in the configuration;
//  - an allocation failure all the same (address space limited): one line, exit code 2;
// and the documented behaviour of
//  - --out holding an earlier run's files (exactly the files a replay writes are removed);
//  - a corrupt image in a replay: skipped, named with the dataset's 0-based frame index and
//    its path, and counted apart in flyvo's summary and in flyvo-replay's metrics.json;
//  - an all-black replay: frames processed, none tracked (no pose output).

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "binary_command.h"
#include "files.h"
#include "temp_dir.h"

namespace {

namespace fs = std::filesystem;
using flyvo::testsupport::binaryCommand;
using flyvo::testsupport::readFile;
using flyvo::testsupport::shellQuote;

struct Outcome {
  int rc = -1;
  std::string out;
  std::string err;
};

class BadInput : public flyvo::testsupport::TempDirTest {
 protected:
  // `prefix` goes before the command (a ulimit); the arguments are shell words already.
  Outcome run(const char* exe, const std::string& args, const std::string& prefix = "") {
    const fs::path out = dir_ / "stdout.txt";
    const fs::path err = dir_ / "stderr.txt";
    const std::string cmd =
        prefix + binaryCommand(exe) + " " + args + " >" + shellQuote(out.string()) + " 2>" + shellQuote(err.string());
    const int status = std::system(cmd.c_str());
    Outcome r;
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readFile(out);
    r.err = readFile(err);
    return r;
  }

  // An image list of `frames` black 320x240 frames at 20 Hz with its camera.yaml; frame
  // `corrupt` (if >= 0) is a .png that is not a PNG. Returns the list's path.
  std::string blackDataset(int frames, int corrupt) {
    const fs::path ds = dir_ / "black";
    fs::create_directories(ds);
    std::ofstream(ds / "camera.yaml") << "%YAML:1.0\n---\nwidth: 320\nheight: 240\ncamera_model: pinhole\n"
                                         "distortion_model: none\nintrinsics: [ 200.0, 200.0, 160.0, 120.0 ]\n";
    std::ofstream list(ds / "frames.txt");
    const cv::Mat black(240, 320, CV_8UC1, cv::Scalar(0));
    for (int i = 0; i < frames; ++i) {
      const std::string name = std::to_string(i) + ".png";
      if (i == corrupt) {
        std::ofstream(ds / name) << "this is not a PNG file\n";
      } else {
        EXPECT_TRUE(cv::imwrite((ds / name).string(), black));
      }
      list << 1000000000LL + 50000000LL * i << ' ' << name << '\n';
    }
    return (ds / "frames.txt").string();
  }

  static void expectOneLineError(const Outcome& r, const std::string& tool, const std::string& what) {
    EXPECT_EQ(r.rc, 2) << r.out << r.err;
    EXPECT_NE(r.err.find(tool + ": "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("terminate called"), std::string::npos) << r.err;
  }
};

TEST_F(BadInput, AFolderAsTheVocabularyIsNamed) {
  const std::string folder = dir_.string();
  expectOneLineError(run(FLYVO_VOCAB_EXE, "info " + shellQuote(folder)), "flyvo-vocab",
                     folder + ": is a folder, expected a vocabulary file");
  const std::string list = blackDataset(3, -1);
  expectOneLineError(
      run(FLYVO_REPLAY_EXE, "--dataset " + shellQuote(list) + " --out " + shellQuote((dir_ / "out").string()) +
                                " --vocabulary " + shellQuote(folder)),
      "flyvo-replay", folder + ": is a folder, expected a vocabulary file");
}

TEST_F(BadInput, AFolderAsTheConfigurationIsNamed) {
  const std::string folder = dir_.string();
  const std::string what = folder + ": is a folder, expected a configuration file (YAML)";
  expectOneLineError(run(FLYVO_REPLAY_EXE, "--config " + shellQuote(folder) + " --print-config"), "flyvo-replay", what);
  expectOneLineError(run(FLYVO_EXE, "--config " + shellQuote(folder)), "flyvo", what);
  const std::string calib = write("flyvo.yaml", "camera: {backend: synth, calibration: " + folder + "}\n");
  expectOneLineError(run(FLYVO_EXE, "--config " + shellQuote(calib)), "flyvo", "is a folder, expected a file");
}

TEST_F(BadInput, SizesOverTheirBudgetAreRefusedBeforeAllocating) {
  const std::string list = blackDataset(3, -1);
  const std::string args =
      "--dataset " + shellQuote(list) + " --out " + shellQuote((dir_ / "out").string()) + " --config ";
  const auto config = [&](const std::string& text) { return args + shellQuote(write("big.yaml", text)); };
  expectOneLineError(run(FLYVO_REPLAY_EXE, config("tracker: {max_features: 100000000}\n")), "flyvo-replay",
                     "tracker.max_features: 100000000 is out of range: expected an integer in [10, 10000]");
  expectOneLineError(run(FLYVO_REPLAY_EXE, config("tracker: {depth_filter: {capacity: 1000000}}\n")), "flyvo-replay",
                     "tracker.depth_filter.capacity: 1000000 is out of range");
  expectOneLineError(run(FLYVO_REPLAY_EXE, config("relocalisation: {max_keyframes: 100000}\n")), "flyvo-replay",
                     "big.yaml:1:18: relocalisation.max_keyframes: relocaliser.max_keyframes = 100000 times "
                     "descriptors_per_keyframe is over the keyframe store's budget of descriptors = 1000000");
  // The map's keyframes hold a pyramid of the camera's size: the budget is checked with it.
  expectOneLineError(
      run(FLYVO_REPLAY_EXE, config("tracker: {map: {max_keyframes: 10000, max_points_per_keyframe: 100000}}\n")),
      "flyvo-replay", "over the map's budget of 1024 MiB");
}

TEST_F(BadInput, ADuplicateKeyNamesBothLines) {
  const std::string yaml = write("dup.yaml", "tracker:\n  min_inliers: 30\n  min_inliers: 40\n");
  expectOneLineError(run(FLYVO_REPLAY_EXE, "--config " + shellQuote(yaml) + " --print-config"), "flyvo-replay",
                     yaml + ":3:3: tracker.min_inliers: duplicate key: also given at line 2");
}

// An exception no library expects (here: the address space exhausted while the odometry
// allocates its pools) is one line and exit code 2, not an abort.
TEST_F(BadInput, AnAllocationFailureIsOneLineAndExitCode2) {
  if (flyvo::testsupport::runsUnderEmulation()) GTEST_SKIP() << "ulimit -v would limit the emulator, not flyvo";
  const std::string list = blackDataset(3, -1);
  // Within the schema's budgets, some 400 MB together: more than the limit leaves after the
  // binary and its libraries are loaded.
  const std::string yaml =
      write("big.yaml", "tracker:\n  depth_filter: {capacity: 100000}\n  map: {max_points: 1000000}\n");
  const Outcome r = run(FLYVO_REPLAY_EXE,
                        "--dataset " + shellQuote(list) + " --out " + shellQuote((dir_ / "out").string()) +
                            " --vocabulary none --config " + shellQuote(yaml),
                        "ulimit -v 450000; ");
  expectOneLineError(r, "flyvo-replay", "flyvo-replay: error: out of memory");
}

TEST_F(BadInput, OutIsClearedOfExactlyTheFilesAReplayWrites) {
  const std::string list = blackDataset(4, -1);
  const fs::path out = dir_ / "out";
  fs::create_directories(out);
  for (const char* stale : {"errors.csv", "trajectory.png", "relocalisations.csv", "metrics.json", "loops.csv"}) {
    std::ofstream(out / stale) << "an earlier run\n";
  }
  std::ofstream(out / "notes.txt") << "the user's own file\n";
  const Outcome r = run(FLYVO_REPLAY_EXE, "--dataset " + shellQuote(list) + " --out " + shellQuote(out.string()));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(
      r.err.find("removed the earlier run's metrics.json, errors.csv, trajectory.png, relocalisations.csv, loops.csv"),
      std::string::npos)
      << r.err;
  // No ground truth, no kidnap trials: this run writes only these two.
  EXPECT_FALSE(fs::exists(out / "errors.csv"));
  EXPECT_FALSE(fs::exists(out / "trajectory.png"));
  EXPECT_FALSE(fs::exists(out / "relocalisations.csv"));
  EXPECT_TRUE(fs::exists(out / "trajectory.tum"));
  EXPECT_EQ(readFile(out / "metrics.json").find("an earlier run"), std::string::npos);
  EXPECT_EQ(readFile(out / "notes.txt"), "the user's own file\n");
  // A folder in the place of an output file is not removed: the run is refused.
  fs::create_directories(out / "errors.csv");
  expectOneLineError(run(FLYVO_REPLAY_EXE, "--dataset " + shellQuote(list) + " --out " + shellQuote(out.string())),
                     "flyvo-replay", (out / "errors.csv").string() + ": is not a file");
}

// flyvo's replay backend and flyvo-replay on an all-black recording with one corrupt image.
TEST_F(BadInput, ACorruptImageIsNamedAndCountedAndBlackFramesAreNotTracked) {
  const std::string list = blackDataset(8, 3);
  const std::string corrupt = (dir_ / "black" / "3.png").string();
  const std::string config = write(
      "flyvo.yaml", "camera: {backend: replay, dataset: " + list + ", paced: false}\npipeline: {threaded: false}\n");
  const Outcome f = run(FLYVO_EXE, "--config " + shellQuote(config));
  ASSERT_EQ(f.rc, 0) << f.out << f.err;
  EXPECT_NE(f.err.find("flyvo: skipped: frame 3: " + corrupt + ": cannot decode image"), std::string::npos) << f.err;
  EXPECT_NE(f.out.find("pipeline: 7 frames captured, 7 processed, 0 tracked (a pose output), 1 skipped (unreadable), "
                       "dropped: 0 stale, 0 no free slot, 0 by the camera;"),
            std::string::npos)
      << f.out;

  const fs::path out = dir_ / "out";
  const Outcome r = run(FLYVO_REPLAY_EXE, "--dataset " + shellQuote(list) + " --out " + shellQuote(out.string()));
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("flyvo-replay: skipped: frame 3: " + corrupt + ": cannot decode image"), std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find("flyvo-replay: 7 frames, 0 tracked (0.0 %), 1 skipped, "), std::string::npos) << r.out;
  const std::string json = readFile(out / "metrics.json");
  EXPECT_NE(json.find("\"frames\": 7,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"tracked_frames\": 0,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"skipped_frames\": 1,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"dropped_frames\": 0,"), std::string::npos) << json;
}

}  // namespace
