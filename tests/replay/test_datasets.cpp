// The three shared real datasets load with the right frames, sizes, calibrations and ground
// truth. Expected numbers come from each folder's SOURCE.md and the raw files.

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "data.h"
#include "dataset_cameras.h"
#include "euroc_camera.h"
#include "expect_camera.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/io/trajectory_io.h"
#include "replay_test_util.h"

namespace flyvo::hal {
namespace {

using test::eurocDir;
using test::kittiDir;
using test::uzhDir;

bool anyWarningContains(const Dataset& d, const std::string& text) {
  for (const std::string& w : d.warnings) {
    if (w.find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(ReplayEurocDataset, LoadsFramesCalibrationAndCameraGroundTruth) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Result<Dataset> d = openDataset(eurocDir());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kEuroc);
  ASSERT_EQ(d->frames.size(), 95u);
  EXPECT_EQ(d->frames.front().t_ns, 1403715273262142976);
  EXPECT_EQ(d->frames.back().t_ns, 1403715277962142976);
  testsupport::expectSameCamera(d->camera, testsupport::eurocCam0());
  EXPECT_DOUBLE_EQ(d->rate_hz, 20.0);

  Eigen::Matrix4d T_BS;
  T_BS << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008, 0.0149672133247,
      0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949, 0, 0, 0, 1;
  EXPECT_LT((d->T_imu_cam.matrix() - T_BS).norm(), 1e-9);

  // Ground truth auto-found in groundtruth/V1_01_easy.csv (body poses), returned as camera poses.
  EXPECT_NE(d->groundtruth_path.find("V1_01_easy.csv"), std::string::npos) << d->groundtruth_path;
  ASSERT_EQ(d->groundtruth.size(), 2895u);
  for (std::size_t i = 0; i < d->frames.size(); ++i) {
    EXPECT_GE(groundTruthIndex(*d, i, 1000), 0) << "frame " << i << " has no ground truth within 1 us";
  }
  const std::ptrdiff_t k = groundTruthIndex(*d, 0);
  ASSERT_EQ(k, 0);
  // First csv row: body at p with attitude q (w, x, y, z); the camera is at T_w_b * T_BS.
  const Eigen::Vector3d p_w_b(0.878895, 2.1834, 0.948427);
  const Eigen::Quaterniond q_w_b = Eigen::Quaterniond(0.069433, -0.824237, -0.106942, -0.551702).normalized();
  const Eigen::Vector3d p_w_c = p_w_b + q_w_b * T_BS.topRightCorner<3, 1>();
  EXPECT_LT((d->groundtruth[0].T_w_c.translation() - p_w_c).norm(), 1e-9);
  const Eigen::Matrix3d R_w_c = q_w_b.toRotationMatrix() * T_BS.topLeftCorner<3, 3>();
  EXPECT_LT((d->groundtruth[0].T_w_c.rotationMatrix() - R_w_c).norm(), 1e-9);
}

TEST(ReplayEurocDataset, ExplicitGroundTruthAndPartialCoverageWarning) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  DatasetOptions options;
  options.groundtruth_path = eurocDir() + "/groundtruth/V1_01_easy_original.txt";  // TUM, body, starts 1.04 s late
  Result<Dataset> d = openDataset(eurocDir() + "/mav0/", options);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->groundtruth.size(), 28712u);
  EXPECT_TRUE(anyWarningContains(*d, "spans 74 of 95 frames")) << ::testing::PrintToString(d->warnings);
}

TEST(ReplayEurocDataset, LoadFrameMatchesTheImageFile) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Result<Dataset> d = openDataset(eurocDir());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 10, &image).isOk());
  ASSERT_EQ(image.width(), 752);
  ASSERT_EQ(image.height(), 480);
  const cv::Mat ref = cv::imread(d->frames[10].image_path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(ref.type(), CV_8UC1);
  EXPECT_EQ(0, std::memcmp(ref.data, image.data(), 752 * 480));
  const std::uint8_t* first = image.data();
  ASSERT_TRUE(loadFrame(*d, 11, &image).isOk());
  EXPECT_EQ(image.data(), first) << "the buffer must be reused, not reallocated";

  Status out_of_range = loadFrame(*d, 95, &image);
  EXPECT_EQ(out_of_range.code(), Errc::kInvalid);
  EXPECT_NE(out_of_range.message().find("95"), std::string::npos) << out_of_range.message();
}

TEST(ReplayKittiDataset, LoadsTheFramesThatExist) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  Result<Dataset> d = openDataset(kittiDir());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kKitti);
  ASSERT_EQ(d->frames.size(), 160u);
  EXPECT_EQ(d->frames[0].t_ns, 0);
  EXPECT_EQ(d->frames[159].t_ns, 16533760000);
  const CameraModel kitti_p0 = testsupport::kittiP0Cam();  // P0 of calib.txt, no distortion
  testsupport::expectSameCamera(d->camera, kitti_p0);
  EXPECT_NEAR(d->rate_hz, 9.6, 0.3);
  ASSERT_EQ(d->groundtruth.size(), 160u);
  EXPECT_TRUE(anyWarningContains(*d, "1101")) << ::testing::PrintToString(d->warnings);
  const Eigen::Vector3d p159 = d->groundtruth[159].T_w_c.translation();
  EXPECT_NEAR(p159.x(), -76.96, 0.005);
  EXPECT_NEAR(p159.y(), 0.94, 0.005);
  EXPECT_NEAR(p159.z(), 15.69, 0.005);
  EXPECT_EQ(groundTruthIndex(*d, 159, 0), 159);

  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 159, &image).isOk());
  EXPECT_EQ(image.width(), 1226);
  EXPECT_EQ(image.height(), 370);
}

TEST(ReplayUzhVamrDataset, LoadsColourJpegsAsGreyWithInvertedPoses) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  DatasetOptions options;  // default 30 Hz
  Result<Dataset> d = openDataset(uzhDir(), options);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kUzhVamr);
  ASSERT_EQ(d->frames.size(), 400u);
  EXPECT_EQ(d->frames[0].t_ns, 0);
  EXPECT_EQ(d->frames[3].t_ns, 100000000);  // (4-1)/30 s
  EXPECT_EQ(d->camera.width, 752);
  EXPECT_EQ(d->camera.height, 480);
  EXPECT_DOUBLE_EQ(d->camera.fx, 420.506712);
  EXPECT_DOUBLE_EQ(d->camera.fy, 420.610940);
  EXPECT_EQ(d->camera.distortion, DistortionModel::kRadTan);
  EXPECT_NEAR(d->camera.d[0], -0.29668127, 1e-6);
  EXPECT_NEAR(d->camera.d[1], 0.08085691, 1e-6);
  ASSERT_EQ(d->groundtruth.size(), 400u);
  EXPECT_EQ(d->groundtruth[3].t_ns, d->frames[3].t_ns);

  // poses.txt line 1 is cam_T_w as axis-angle + t; the camera centre is -R^T t.
  const Eigen::Vector3d w(-0.372483192214, 0.0397022486165, 0.0650393402332);
  const Eigen::Vector3d t(-0.107035863625, -0.147065242923, 0.398512498053);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  EXPECT_LT((d->groundtruth[0].T_w_c.translation() - (-R.transpose() * t)).norm(), 1e-12);

  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 399, &image).isOk());
  EXPECT_EQ(image.width(), 752);
  EXPECT_EQ(image.height(), 480);
  const cv::Mat colour = cv::imread(d->frames[399].image_path, cv::IMREAD_COLOR);
  ASSERT_EQ(colour.channels(), 3);  // the file really is colour
  int lo = 255;
  int hi = 0;
  for (int i = 0; i < 752 * 480; ++i) {
    lo = std::min<int>(lo, image.data()[i]);
    hi = std::max<int>(hi, image.data()[i]);
  }
  EXPECT_GT(hi - lo, 100) << "a checkerboard frame must have contrast";
}

}  // namespace
}  // namespace flyvo::hal
