// flyvo-synth writes the built-in dataset; the replay reader must load it exactly as written:
// every frame, the calibration, and ground truth that is the scenario's camera trajectory.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include "binary_command.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/synth/synth.h"
#include "temp_dir.h"

namespace flyvo {
namespace {

namespace fs = std::filesystem;

int runSynth(const std::string& args) {
  const std::string cmd = testsupport::binaryCommand(FLYVO_SYNTH_EXE) + " " + args + " > /dev/null 2>&1";
  return std::system(cmd.c_str());
}

std::map<std::string, std::string> snapshot(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    files[fs::relative(e.path(), root).string()] =
        std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return files;
}

TEST(SynthDataset, SurveyLoadsThroughTheEurocReaderWithItsTrajectory) {
  const fs::path out = testsupport::scratchPath("survey");
  ASSERT_EQ(runSynth("--scenario survey --seed 1 --duration 0.5 --out " + out.string()), 0);

  auto dataset = hal::openDataset(out.string(), hal::DatasetOptions{});
  ASSERT_TRUE(dataset.isOk()) << dataset.status().toString();
  EXPECT_EQ(dataset->format, hal::DatasetFormat::kEuroc);
  ASSERT_EQ(dataset->frames.size(), 35u);  // 0.5 s at 70 Hz

  const CameraModel expected = synth::defaultCamera();
  EXPECT_EQ(dataset->camera.width, expected.width);
  EXPECT_EQ(dataset->camera.height, expected.height);
  EXPECT_DOUBLE_EQ(dataset->camera.fx, expected.fx);
  EXPECT_EQ(dataset->camera.distortion, expected.distortion);
  EXPECT_NEAR(dataset->rate_hz, 70.0, 1e-9);

  // Ground truth, brought into the camera frame through T_BS, is the scenario's T_w_c(t).
  const synth::Scenario scenario(synth::ScenarioKind::kSurvey);
  ASSERT_EQ(dataset->groundtruth.size(), dataset->frames.size());
  const std::int64_t t0 = dataset->frames.front().t_ns;
  for (std::size_t i = 0; i < dataset->frames.size(); ++i) {
    const StampedPose& gt = dataset->groundtruth[i];
    EXPECT_EQ(gt.t_ns, dataset->frames[i].t_ns);
    const SE3 T_w_c = scenario.T_w_c(static_cast<double>(gt.t_ns - t0) * 1e-9);
    EXPECT_LT((gt.T_w_c.translation() - T_w_c.translation()).norm(), 1e-6) << "frame " << i;
    EXPECT_LT(gt.T_w_c.unitQuaternion().angularDistance(T_w_c.unitQuaternion()), 1e-6) << "frame " << i;
  }

  Image8 image;
  for (std::size_t i : {std::size_t{0}, dataset->frames.size() - 1}) {
    ASSERT_TRUE(hal::loadFrame(*dataset, i, &image).isOk());
    EXPECT_EQ(image.width(), expected.width);
    EXPECT_EQ(image.height(), expected.height);
  }
  fs::remove_all(out);
}

TEST(SynthDataset, SameSeedGivesByteIdenticalFolders) {
  const fs::path a = testsupport::scratchPath("a"), b = testsupport::scratchPath("b");
  const std::string args = "--scenario survey --seed 1 --duration 0.2 --noise 2 --out ";
  ASSERT_EQ(runSynth(args + a.string()), 0);
  ASSERT_EQ(runSynth(args + b.string() + " --threads 1"), 0);
  const auto sa = snapshot(a), sb = snapshot(b);
  ASSERT_EQ(sa.size(), sb.size());
  EXPECT_GT(sa.size(), 14u);
  for (const auto& [name, bytes] : sa) {
    const auto it = sb.find(name);
    ASSERT_NE(it, sb.end()) << name;
    EXPECT_TRUE(bytes == it->second) << name << " differs";
  }
  // A different seed is a different world.
  const fs::path c = testsupport::scratchPath("c");
  ASSERT_EQ(runSynth("--scenario survey --seed 2 --duration 0.2 --noise 2 --out " + c.string()), 0);
  const auto sc = snapshot(c);
  const std::string first_png = "mav0/cam0/data/" + std::to_string(std::int64_t{1'600'000'000'000'000'000}) + ".png";
  ASSERT_TRUE(sa.count(first_png) && sc.count(first_png));
  EXPECT_FALSE(sa.at(first_png) == sc.at(first_png));
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(c);
}

}  // namespace
}  // namespace flyvo
