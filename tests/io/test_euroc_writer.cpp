// EuRoC folder writer: layout, determinism and refusal of bad input. The read-back round trip
// through the dataset reader lives in tests/replay.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include <unistd.h>

#include "dataset_cameras.h"
#include "flyvo/io/euroc_writer.h"
#include "flyvo/io/trajectory_io.h"
#include "temp_dir.h"

namespace flyvo::io {
namespace {

namespace fs = std::filesystem;

class IoEurocWriter : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testsupport::scratchPath();  // the writer creates it
    camera_ =
        testsupport::makeCamera(64, 48, 50.5, 51.25, 31.5, 23.5, DistortionModel::kRadTan, {-0.25, 0.07, 1e-4, -2e-5});
    image_.resize(camera_.width, camera_.height);
  }
  void TearDown() override { fs::remove_all(dir_); }

  void fillImage(int seed) {
    for (int y = 0; y < image_.height(); ++y) {
      for (int x = 0; x < image_.width(); ++x) {
        image_.data()[y * image_.width() + x] = static_cast<std::uint8_t>((x * 7 + y * 13 + seed * 31) ^ (x * y));
      }
    }
  }

  EurocWriterOptions options(const std::string& sub) const {
    EurocWriterOptions o;
    o.root = (dir_ / sub).string();
    o.camera = camera_;
    o.T_imu_cam = SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
                      Eigen::Vector3d(0.01, -0.02, 0.03));
    o.rate_hz = 25.0;
    return o;
  }

  // Writes the same three frames and poses into root <sub>.
  void writeSequence(const std::string& sub) {
    EurocWriter writer;
    ASSERT_TRUE(writer.open(options(sub)).isOk());
    for (int i = 0; i < 3; ++i) {
      fillImage(i);
      const std::int64_t t_ns = 1000000000 + 40000000LL * i;
      ASSERT_TRUE(writer.addFrame(t_ns, image_.view().asConst()).isOk());
      ASSERT_TRUE(writer.addGroundTruth(t_ns, SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(i, 0, 1))).isOk());
    }
    EXPECT_EQ(writer.frameCount(), 3u);
    ASSERT_TRUE(writer.close().isOk());
  }

  fs::path dir_;
  CameraModel camera_;
  Image8 image_;
};

TEST_F(IoEurocWriter, WritesEurocLayout) {
  writeSequence("a");
  const fs::path cam = dir_ / "a" / "mav0" / "cam0";
  EXPECT_TRUE(fs::is_regular_file(cam / "data" / "1000000000.png"));
  EXPECT_TRUE(fs::is_regular_file(cam / "data" / "1080000000.png"));
  EXPECT_EQ(testsupport::readFile(cam / "data.csv"),
            "#timestamp [ns],filename\n1000000000,1000000000.png\n1040000000,1040000000.png\n"
            "1080000000,1080000000.png\n");
  const std::string yaml = testsupport::readFile(cam / "sensor.yaml");
  EXPECT_EQ(yaml.rfind("%YAML:1.0\n", 0), 0u);
  for (const char* line :
       {"resolution: [64, 48]", "intrinsics: [50.5, 51.25, 31.5, 23.5]", "distortion_model: radial-tangential",
        "distortion_coefficients: [-0.25, 0.07, 1e-04, -2e-05]", "rate_hz: 25", "T_BS:"})
    EXPECT_NE(yaml.find(line), std::string::npos) << line << "\n" << yaml;

  // Ground truth reads back as the body poses written.
  Result<Trajectory> gt = readEurocCsv((dir_ / "a" / "mav0" / "state_groundtruth_estimate0" / "data.csv").string());
  ASSERT_TRUE(gt.isOk()) << gt.status().toString();
  ASSERT_EQ(gt->size(), 3u);
  EXPECT_EQ((*gt)[2].t_ns, 1080000000);
  EXPECT_LT(((*gt)[2].T_w_c.translation() - Eigen::Vector3d(2, 0, 1)).norm(), 1e-15);
}

TEST_F(IoEurocWriter, IdenticalInputGivesIdenticalBytes) {
  writeSequence("a");
  writeSequence("b");
  for (const char* rel :
       {"mav0/cam0/data/1000000000.png", "mav0/cam0/data/1040000000.png", "mav0/cam0/data/1080000000.png",
        "mav0/cam0/data.csv", "mav0/cam0/sensor.yaml", "mav0/state_groundtruth_estimate0/data.csv"}) {
    const std::string a = testsupport::readFile(dir_ / "a" / rel);
    const std::string b = testsupport::readFile(dir_ / "b" / rel);
    ASSERT_FALSE(a.empty()) << rel;
    EXPECT_EQ(a, b) << rel;
  }
  // Different pixels must give different bytes (the comparison above is not vacuous).
  EXPECT_NE(testsupport::readFile(dir_ / "a" / "mav0/cam0/data/1000000000.png"),
            testsupport::readFile(dir_ / "a" / "mav0/cam0/data/1040000000.png"));
}

TEST_F(IoEurocWriter, CameraGroundTruthIsStoredAsBodyPose) {
  EurocWriter writer;
  const EurocWriterOptions o = options("c");
  ASSERT_TRUE(writer.open(o).isOk());
  const SE3 T_w_c(Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitY())), Eigen::Vector3d(3, 2, 1));
  ASSERT_TRUE(writer.addCameraGroundTruth(5, T_w_c).isOk());
  ASSERT_TRUE(writer.close().isOk());
  TrajectoryReadOptions read;
  read.T_imu_cam = o.T_imu_cam;
  Result<Trajectory> gt = readEurocCsv((dir_ / "c/mav0/state_groundtruth_estimate0/data.csv").string(), read);
  ASSERT_TRUE(gt.isOk()) << gt.status().toString();
  EXPECT_LT(((*gt)[0].T_w_c.translation() - T_w_c.translation()).norm(), 1e-12);
  EXPECT_LT((*gt)[0].T_w_c.unitQuaternion().angularDistance(T_w_c.unitQuaternion()), 1e-12);
}

TEST_F(IoEurocWriter, RefusesBadInput) {
  EurocWriter writer;
  EurocWriterOptions bad = options("d");
  bad.camera.fx = 0.0;
  Status s = writer.open(bad);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("fx"), std::string::npos) << s.message();
  bad = options("d");
  bad.png_compression = 12;
  s = writer.open(bad);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("png_compression"), std::string::npos) << s.message();

  EXPECT_FALSE(writer.addFrame(0, image_.view().asConst()).isOk());  // not open

  ASSERT_TRUE(writer.open(options("d")).isOk());
  fillImage(0);
  ASSERT_TRUE(writer.addFrame(100, image_.view().asConst()).isOk());
  s = writer.addFrame(100, image_.view().asConst());
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("not after"), std::string::npos) << s.message();

  Image8 wrong(32, 48);
  s = writer.addFrame(200, wrong.view().asConst());
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("32x48"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("64x48"), std::string::npos) << s.message();
  ASSERT_TRUE(writer.close().isOk());
}

}  // namespace
}  // namespace flyvo::io
