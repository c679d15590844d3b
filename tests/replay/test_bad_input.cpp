// Bad datasets: each error must name the file (and line where there is one). Broken datasets
// are built in a temporary folder from a few real EuRoC frames.

#include <gtest/gtest.h>

#include "data.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "replay_test_util.h"

namespace flyvo::hal {
namespace {

using test::readFile;
using test::writeFile;
namespace fs = std::filesystem;

class ReplayBadInput : public test::TempDirTest {};

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST_F(ReplayBadInput, MissingFolderIsNamed) {
  const std::string path = (dir_ / "no_such_dataset").string();
  Result<Dataset> d = openDataset(path);
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(d.status().message(), path)) << d.status().message();
}

TEST_F(ReplayBadInput, UnknownLayoutSaysWhatWasLookedFor) {
  fs::create_directories(dir_ / "empty");
  Result<Dataset> d = openDataset((dir_ / "empty").string());
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kUnsupported);
  EXPECT_TRUE(contains(d.status().message(), (dir_ / "empty").string())) << d.status().message();
  EXPECT_TRUE(contains(d.status().message(), "data.csv")) << d.status().message();
}

// Replays the 5-frame copy and checks frame 2 was reported, skipped, and replay went on.
void expectFrameTwoSkipped(const fs::path& root, const fs::path& bad_png, Errc expected_code) {
  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  ASSERT_EQ(d->frames.size(), 5u);
  ReplayCamera camera(std::move(*d));
  StreamConfig config;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  std::vector<std::uint64_t> sequences;
  std::vector<std::uint32_t> dropped;
  FrameView frame;
  DequeueResult r;
  while ((r = camera.dequeue(0, &frame)) == DequeueResult::kFrame) {
    sequences.push_back(frame.meta.sequence);
    dropped.push_back(frame.meta.dropped_before);
    camera.requeue(frame);
  }
  EXPECT_EQ(r, DequeueResult::kEndOfStream);
  EXPECT_EQ(camera.lastError().code(), Errc::kEndOfStream);
  EXPECT_EQ(sequences, (std::vector<std::uint64_t>{0, 1, 3, 4}));
  EXPECT_EQ(dropped, (std::vector<std::uint32_t>{0, 0, 1, 0}));
  EXPECT_EQ(camera.stats().delivered, 4u);
  EXPECT_EQ(camera.stats().skipped, 1u);
  ASSERT_EQ(camera.skipMessages().size(), 1u);
  EXPECT_TRUE(contains(camera.skipMessages()[0], bad_png.string())) << camera.skipMessages()[0];
  EXPECT_TRUE(contains(camera.skipMessages()[0], "frame 2")) << camera.skipMessages()[0];

  // loadFrame gives the same verdict with the file named.
  Image8 image;
  Status s = loadFrame(camera.dataset(), 2, &image);
  EXPECT_EQ(s.code(), expected_code);
  EXPECT_TRUE(contains(s.message(), bad_png.string())) << s.message();
}

TEST_F(ReplayBadInput, MissingPngMidSequenceIsReportedSkippedAndReplayGoesOn) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("missing", 5, &pngs);
  fs::remove(pngs[2]);
  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  bool warned = false;
  for (const std::string& w : d->warnings) warned = warned || contains(w, pngs[2].string());
  EXPECT_TRUE(warned) << ::testing::PrintToString(d->warnings);
  expectFrameTwoSkipped(root, pngs[2], Errc::kNotFound);
}

TEST_F(ReplayBadInput, FolderInPlaceOfAPngIsNamedSkippedAndReplayGoesOn) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("folder", 5, &pngs);
  fs::remove(pngs[2]);
  fs::create_directories(pngs[2]);
  expectFrameTwoSkipped(root, pngs[2], Errc::kInvalid);
  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  Image8 image;
  EXPECT_EQ(loadFrame(*d, 2, &image).message(), pngs[2].string() + ": is a folder, expected an image file");
  // The camera also counts it apart from what a device drops.
  ReplayCamera camera(std::move(*d));
  StreamConfig config;
  ASSERT_NE(camera.configure(config).status, ConfigStatus::kInvalid);
  ASSERT_TRUE(camera.start().isOk());
  FrameView frame;
  while (camera.dequeue(0, &frame) == DequeueResult::kFrame) camera.requeue(frame);
  EXPECT_EQ(camera.skippedFrames(), 1u);
}

TEST_F(ReplayBadInput, CorruptPngMidSequenceIsReportedSkippedAndReplayGoesOn) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("corrupt", 5, &pngs);
  const std::string bytes = readFile(pngs[2]);
  writeFile(pngs[2], bytes.substr(0, 60));  // a truncated PNG: valid signature, no image data
  expectFrameTwoSkipped(root, pngs[2], Errc::kCorrupt);
}

TEST_F(ReplayBadInput, GarbagePngMidSequenceIsReportedSkippedAndReplayGoesOn) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("garbage", 5, &pngs);
  writeFile(pngs[2], std::string(5000, '\x5a'));
  expectFrameTwoSkipped(root, pngs[2], Errc::kCorrupt);
}

TEST_F(ReplayBadInput, WrongSizeImageMidSequenceIsReportedSkippedAndReplayGoesOn) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("small", 5, &pngs);
  // A valid 8-bit PNG of another size (taken from the KITTI excerpt).
  fs::copy_file(fs::path(test::kittiDir()) / "image_0" / "000000.png", pngs[2], fs::copy_options::overwrite_existing);
  expectFrameTwoSkipped(root, pngs[2], Errc::kInvalid);
}

TEST_F(ReplayBadInput, NonMonotonicFrameTimestampsNameTheLine) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("order", 5);
  const fs::path csv = root / "mav0" / "cam0" / "data.csv";
  std::string text = readFile(csv);
  // Swap data lines 3 and 4 (file lines 4 and 5).
  std::vector<std::string> lines;
  std::size_t start = 0;
  for (std::size_t nl; (nl = text.find('\n', start)) != std::string::npos; start = nl + 1) {
    lines.push_back(text.substr(start, nl - start));
  }
  std::swap(lines[3], lines[4]);
  text.clear();
  for (const std::string& l : lines) text += l + "\n";
  writeFile(csv, text);
  Result<Dataset> d = openDataset(root.string());
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(d.status().message(), csv.string() + ":5")) << d.status().message();
}

TEST_F(ReplayBadInput, NonMonotonicGroundTruthNamesTheLine) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("gt_order", 3);
  const fs::path gt = dir_ / "gt.csv";
  writeFile(gt, "#t,x,y,z,qw,qx,qy,qz\n1403715273262142976,0,0,0,1,0,0,0\n1403715273162142976,0,0,0,1,0,0,0\n");
  DatasetOptions options;
  options.groundtruth_path = gt.string();
  Result<Dataset> d = openDataset(root.string(), options);
  ASSERT_FALSE(d.isOk());
  EXPECT_TRUE(contains(d.status().message(), gt.string() + ":3")) << d.status().message();
}

TEST_F(ReplayBadInput, CalibrationSizeMismatchNamesCalibrationAndImage) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  std::vector<fs::path> pngs;
  const fs::path root = makeEurocCopy("size", 3, &pngs);
  const fs::path yaml = root / "mav0" / "cam0" / "sensor.yaml";
  std::string text = readFile(yaml);
  const std::size_t at = text.find("resolution: [752, 480]");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 22, "resolution: [640, 480]");
  writeFile(yaml, text);
  Result<Dataset> d = openDataset(root.string());
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(d.status().message(), yaml.string())) << d.status().message();
  EXPECT_TRUE(contains(d.status().message(), pngs[0].string())) << d.status().message();
  EXPECT_TRUE(contains(d.status().message(), "752x480")) << d.status().message();
}

TEST_F(ReplayBadInput, EmptyGroundTruthFileSaysSo) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("gt_empty", 3);
  const fs::path gt = dir_ / "empty_gt.csv";
  writeFile(gt, "");
  DatasetOptions options;
  options.groundtruth_path = gt.string();
  Result<Dataset> d = openDataset(root.string(), options);
  ASSERT_FALSE(d.isOk());
  EXPECT_TRUE(contains(d.status().message(), gt.string())) << d.status().message();
  EXPECT_TRUE(contains(d.status().message(), "empty")) << d.status().message();

  // The same through the auto-found ASL location.
  writeFile(root / "mav0" / "state_groundtruth_estimate0" / "data.csv", "#timestamp, p_RS_R_x [m]\n");
  Result<Dataset> d2 = openDataset(root.string());
  ASSERT_FALSE(d2.isOk());
  EXPECT_TRUE(contains(d2.status().message(), "state_groundtruth_estimate0/data.csv")) << d2.status().message();
  EXPECT_TRUE(contains(d2.status().message(), "empty")) << d2.status().message();
}

TEST_F(ReplayBadInput, EmptyFrameListSaysSo) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("no_frames", 0);
  Result<Dataset> d = openDataset(root.string());
  ASSERT_FALSE(d.isOk());
  EXPECT_TRUE(contains(d.status().message(), "data.csv")) << d.status().message();
  EXPECT_TRUE(contains(d.status().message(), "empty")) << d.status().message();
}

TEST_F(ReplayBadInput, MalformedFrameListLineIsNamed) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("bad_line", 3);
  const fs::path csv = root / "mav0" / "cam0" / "data.csv";
  writeFile(csv, readFile(csv) + "notanumber,x.png\n");
  Result<Dataset> d = openDataset(root.string());
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kCorrupt);
  EXPECT_TRUE(contains(d.status().message(), csv.string() + ":5")) << d.status().message();
}

TEST_F(ReplayBadInput, TumFolderWithoutCalibrationNamesTheExpectedFile) {
  writeFile(dir_ / "tum" / "rgb.txt", "# color images\n1.0 rgb/1.png\n");
  Result<Dataset> d = openDataset((dir_ / "tum").string());
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(d.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(d.status().message(), (dir_ / "tum" / "camera.yaml").string())) << d.status().message();
}

TEST_F(ReplayBadInput, CorruptSensorYamlNamesTheFile) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path root = makeEurocCopy("yaml", 3);
  const fs::path yaml = root / "mav0" / "cam0" / "sensor.yaml";
  writeFile(yaml, "%YAML:1.0\nintrinsics: [1, 2\n");
  Result<Dataset> d = openDataset(root.string());
  ASSERT_FALSE(d.isOk());
  EXPECT_TRUE(contains(d.status().message(), yaml.string())) << d.status().message();
}

}  // namespace
}  // namespace flyvo::hal
