#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "data.h"
#include "dataset_cameras.h"
#include "euroc_camera.h"
#include "expect_camera.h"
#include "flyvo/camera/calibration.h"
#include "temp_dir.h"

namespace flyvo {
namespace {

namespace fs = std::filesystem;

using testsupport::dataDir;

// Replaces the first occurrence of `from`; fails the test if it is not there, so an edit of
// the fixture text cannot silently turn a negative test into a positive one.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "fixture text lacks '" << from << "'";
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

using CalibFiles = testsupport::TempDirTest;

// ---- EuRoC sensor.yaml -------------------------------------------------------------------

const fs::path kEuroc = fs::path("euroc_v1_01_easy_micro") / "mav0" / "cam0" / "sensor.yaml";

void expectEurocCam0(const CameraCalibration& c) {
  // Values from the dataset's SOURCE.md.
  testsupport::expectSameCamera(c.camera, testsupport::eurocCam0());
  EXPECT_DOUBLE_EQ(c.rate_hz, 20.0);
  ASSERT_TRUE(c.has_T_imu_cam);
  Eigen::Matrix4d T_BS;
  T_BS << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,  //
      0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,          //
      -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,      //
      0.0, 0.0, 0.0, 1.0;
  // The rotation goes through a quaternion; Kalibr's 12 digits are orthonormal to ~1e-11.
  EXPECT_LT((c.T_imu_cam.matrix() - T_BS).cwiseAbs().maxCoeff(), 1e-9) << c.T_imu_cam.matrix();
  // T_B_C maps camera points into the body frame: the optical axis is about body +x.
  const Eigen::Vector3d z_in_body = c.T_imu_cam.rotationMatrix() * Eigen::Vector3d::UnitZ();
  EXPECT_GT(z_in_body.z(), 0.99);
}

TEST(CalibEuroc, LoadsCam0) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path path = dataDir() / kEuroc;
  Result<CameraCalibration> c = loadEurocSensorYaml(path.string());
  ASSERT_TRUE(c.isOk()) << c.status().toString();
  expectEurocCam0(*c);
}

TEST(CalibEuroc, LoopClosureCopyIsTheSameCalibration) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path path = dataDir() / "euroc_v1_01_easy_micro" / "loop_closure_pairs" / "sensorLeft.yaml";
  Result<CameraCalibration> c = loadEurocSensorYaml(path.string());
  ASSERT_TRUE(c.isOk()) << c.status().toString();
  expectEurocCam0(*c);
}

TEST(CalibEuroc, MatchesTheRecordedImageSize) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Result<CameraCalibration> c = loadEurocSensorYaml((dataDir() / kEuroc).string());
  ASSERT_TRUE(c.isOk()) << c.status().toString();
  const fs::path img = dataDir() / "euroc_v1_01_easy_micro" / "mav0" / "cam0" / "data" / "1403715273262142976.png";
  const cv::Mat m = cv::imread(img.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(m.empty()) << img;
  EXPECT_TRUE(checkImageSize(c->camera, m.cols, m.rows, img.string()).isOk());
}

class CalibEurocBad : public CalibFiles {
 protected:
  std::string original() { return testsupport::readFile(dataDir() / kEuroc); }
  // Loads a modified copy and checks the failure names the file and the key.
  void expectFailure(const std::string& text, Errc code, const std::string& key, const std::string& detail = "") {
    const std::string path = write("sensor.yaml", text);
    Result<CameraCalibration> c = loadEurocSensorYaml(path);
    ASSERT_FALSE(c.isOk());
    EXPECT_EQ(c.status().code(), code) << c.status().toString();
    EXPECT_TRUE(contains(c.status().message(), path)) << c.status().message();
    EXPECT_TRUE(contains(c.status().message(), key)) << c.status().message();
    if (!detail.empty()) {
      EXPECT_TRUE(contains(c.status().message(), detail)) << c.status().message();
    }
  }
};

TEST_F(CalibEurocBad, MissingFile) {
  const std::string path = (dir_ / "nope" / "sensor.yaml").string();
  Result<CameraCalibration> c = loadEurocSensorYaml(path);
  ASSERT_FALSE(c.isOk());
  EXPECT_EQ(c.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(c.status().message(), path)) << c.status().message();
}

TEST_F(CalibEurocBad, ContentAfterDocumentMarkerIsRefusedNotParsed) {
  // OpenCV's parser would never return on this text.
  expectFailure("--- -a\n3\nc\n", Errc::kCorrupt, ":1: not valid YAML", "'---'");
}

TEST_F(CalibEurocBad, EmptyKeyInANestedMapIsNotValidYaml) {
  // OpenCV's parser throws std::length_error on it.
  expectFailure("a:\n  b: 1\n  :t", Errc::kCorrupt, "not valid YAML");
}

TEST_F(CalibEurocBad, MissingIntrinsics) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "intrinsics:", "intrinsics_typo:"), Errc::kNotFound, "'intrinsics'");
}

TEST_F(CalibEurocBad, MissingTransform) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "T_BS:", "T_XX:"), Errc::kNotFound, "'T_BS'");
}

TEST_F(CalibEurocBad, MissingRate) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "rate_hz: 20", "fps: 20"), Errc::kNotFound, "'rate_hz'");
}

TEST_F(CalibEurocBad, NonPositiveFocalLength) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "[458.654, 457.296", "[458.654, -457.296"), Errc::kInvalid, "intrinsics", "fy");
  expectFailure(replaced(original(), "[458.654, 457.296", "[0.0, 457.296"), Errc::kInvalid, "intrinsics", "fx");
}

TEST_F(CalibEurocBad, UnknownDistortionModel) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "radial-tangential", "double-sphere"), Errc::kUnsupported, "'distortion_model'",
                "'double-sphere'");
}

TEST_F(CalibEurocBad, UnsupportedCameraModel) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "camera_model: pinhole", "camera_model: omni"), Errc::kUnsupported,
                "'camera_model'", "omni");
}

TEST_F(CalibEurocBad, WrongNumberOfCoefficients) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), ", 1.76187114e-05]", "]"), Errc::kInvalid, "'distortion_coefficients'",
                "has 3 numbers");
  expectFailure(replaced(original(), ", 1.76187114e-05]", ", 1.76187114e-05, 0.01]"), Errc::kInvalid,
                "'distortion_coefficients'", "has 5 numbers");
}

TEST_F(CalibEurocBad, WrongNumberOfIntrinsics) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), ", 248.375]", "]"), Errc::kInvalid, "'intrinsics'", "has 3 numbers");
}

TEST_F(CalibEurocBad, NonNumericCoefficient) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "0.07395907", "abc"), Errc::kCorrupt, "'distortion_coefficients'", "element 1");
}

TEST_F(CalibEurocBad, TransformNotRigid) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "0.999557249008", "0.5"), Errc::kInvalid, "'T_BS'", "orthonormal");
  expectFailure(replaced(original(), "rows: 4", "rows: 3"), Errc::kInvalid, "'T_BS'", "3x4");
}

TEST_F(CalibEurocBad, PrincipalPointOutsideResolution) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  expectFailure(replaced(original(), "resolution: [752, 480]", "resolution: [320, 240]"), Errc::kInvalid, "resolution",
                "cx");
}

TEST_F(CalibEurocBad, NotYamlNamesTheLine) {
  expectFailure("%YAML:1.0\nintrinsics: [1, 2\n  : : ]]\n", Errc::kCorrupt, "line 3");
  // Without a directive flyvo adds one in front; the line reported is still the file's own.
  expectFailure("rate_hz: 20\nintrinsics: [1, 2\n  : : ]]\n", Errc::kCorrupt, "line 3");
  expectFailure("", Errc::kCorrupt, "empty");
  expectFailure("[1, 2, 3]\n", Errc::kCorrupt, "mapping");
}

class CalibEurocVariants : public CalibFiles {};

TEST_F(CalibEurocVariants, LoadsWithoutTheYamlDirective) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  // cv::FileStorage alone would take such a file (Kalibr writes no %YAML line) for XML.
  std::string text = testsupport::readFile(dataDir() / kEuroc);
  ASSERT_EQ(text.compare(0, 10, "%YAML:1.0\n"), 0);
  const std::string path = write("sensor.yaml", text.substr(10));
  Result<CameraCalibration> c = loadEurocSensorYaml(path);
  ASSERT_TRUE(c.isOk()) << c.status().toString();
  expectEurocCam0(*c);
}

// ---- KITTI calib.txt ---------------------------------------------------------------------

const fs::path kKitti = fs::path("kitti_odometry_07_first160") / "calib.txt";

TEST(CalibKitti, LoadsP0) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  Result<CameraModel> cam = loadKittiCalib((dataDir() / kKitti).string(), "P0", 1226, 370);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  EXPECT_EQ(cam->width, 1226);
  EXPECT_EQ(cam->height, 370);
  EXPECT_DOUBLE_EQ(cam->fx, 707.0912);
  EXPECT_DOUBLE_EQ(cam->fy, 707.0912);
  EXPECT_DOUBLE_EQ(cam->cx, 601.8873);
  EXPECT_DOUBLE_EQ(cam->cy, 183.1104);
  EXPECT_EQ(cam->distortion, DistortionModel::kNone);
}

TEST(CalibKitti, MatchesTheRecordedImageSize) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  Result<CameraModel> cam = loadKittiCalib((dataDir() / kKitti).string(), "P0", 1226, 370);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  const fs::path img = dataDir() / "kitti_odometry_07_first160" / "image_0" / "000000.png";
  const cv::Mat m = cv::imread(img.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(m.empty()) << img;
  EXPECT_TRUE(checkImageSize(*cam, m.cols, m.rows, img.string()).isOk());
}

TEST(CalibKitti, ChoosesTheLineByName) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  // P2 (left colour camera) has the same intrinsics in this file; CalibKittiBad's
  // DistinguishesLinesByName proves the line choice. Here: another name loads, a missing one
  // is reported with the names that do exist.
  Result<CameraModel> p2 = loadKittiCalib((dataDir() / kKitti).string(), "P2", 1226, 370);
  ASSERT_TRUE(p2.isOk()) << p2.status().toString();
  EXPECT_DOUBLE_EQ(p2->fx, 707.0912);
  const std::string path = (dataDir() / kKitti).string();
  Result<CameraModel> p4 = loadKittiCalib(path, "P4", 1226, 370);
  ASSERT_FALSE(p4.isOk());
  EXPECT_EQ(p4.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(p4.status().message(), path)) << p4.status().message();
  EXPECT_TRUE(contains(p4.status().message(), "'P4:'")) << p4.status().message();
  EXPECT_TRUE(contains(p4.status().message(), "P0, P1, P2, P3")) << p4.status().message();
}

class CalibKittiBad : public CalibFiles {};

TEST_F(CalibKittiBad, DistinguishesLinesByName) {
  // A file where P0 and P1 differ: the loader must return the line asked for.
  const std::string path = write("calib.txt",
                                 "P0: 100 0 50 0 0 200 40 0 0 0 1 0\n"
                                 "P1: 300 0 60 -10 0 310 45 0 0 0 1 0\n");
  Result<CameraModel> p1 = loadKittiCalib(path, "P1", 120, 90);
  ASSERT_TRUE(p1.isOk()) << p1.status().toString();
  EXPECT_EQ(p1->fx, 300.0);
  EXPECT_EQ(p1->fy, 310.0);
  EXPECT_EQ(p1->cx, 60.0);
  EXPECT_EQ(p1->cy, 45.0);
}

TEST_F(CalibKittiBad, MissingFile) {
  const std::string path = (dir_ / "calib.txt").string();
  Result<CameraModel> cam = loadKittiCalib(path, "P0", 1226, 370);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(cam.status().message(), path)) << cam.status().message();
}

TEST_F(CalibKittiBad, WrongCountNamesLine) {
  const std::string path = write("calib.txt",
                                 "P0: 100 0 50 0 0 200 40 0 0 0 1 0\n"
                                 "P1: 100 0 50 0 0 200 40 0 0 0 1\n");
  Result<CameraModel> cam = loadKittiCalib(path, "P1", 120, 90);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(cam.status().message(), path + ":2: P1")) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "11 numbers")) << cam.status().message();
}

TEST_F(CalibKittiBad, NotANumber) {
  const std::string path = write("calib.txt", "P0: 100 0 50 0 0 2x0 40 0 0 0 1 0\n");
  Result<CameraModel> cam = loadKittiCalib(path, "P0", 120, 90);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kCorrupt);
  EXPECT_TRUE(contains(cam.status().message(), path + ":1: P0")) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "'2x0'")) << cam.status().message();
}

TEST_F(CalibKittiBad, NonPositiveFocalLength) {
  const std::string path = write("calib.txt", "P0: -100 0 50 0 0 200 40 0 0 0 1 0\n");
  Result<CameraModel> cam = loadKittiCalib(path, "P0", 120, 90);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(cam.status().message(), path + ":1: P0")) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "fx")) << cam.status().message();
}

TEST_F(CalibKittiBad, NotARectifiedProjection) {
  const std::string path = write("calib.txt", "P0: 100 3 50 0 0 200 40 0 0 0 1 0\n");
  Result<CameraModel> cam = loadKittiCalib(path, "P0", 120, 90);
  ASSERT_FALSE(cam.isOk());
  EXPECT_TRUE(contains(cam.status().message(), path + ":1: P0")) << cam.status().message();
}

// ---- UZH VAMR K.txt + D.txt --------------------------------------------------------------

const fs::path kUzh = "uzh_vamr_ex1_checkerboard_first400";

TEST(CalibUzh, LoadsAndConvertsToNormalisedRadTan) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  Result<CameraModel> cam =
      loadUzhCalib((dataDir() / kUzh / "K.txt").string(), (dataDir() / kUzh / "D.txt").string(), 752, 480);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  EXPECT_DOUBLE_EQ(cam->fx, 420.506712);
  EXPECT_DOUBLE_EQ(cam->fy, 420.610940);
  EXPECT_DOUBLE_EQ(cam->cx, 355.208298);
  EXPECT_DOUBLE_EQ(cam->cy, 250.336787);
  EXPECT_EQ(cam->distortion, DistortionModel::kRadTan);
  // SOURCE.md gives these to 8 decimals.
  EXPECT_NEAR(cam->d[0], -0.29668127, 5e-9);
  EXPECT_NEAR(cam->d[1], 0.08085691, 5e-9);
  EXPECT_EQ(cam->d[2], 0.0);
  EXPECT_EQ(cam->d[3], 0.0);
}

TEST(CalibUzh, AgreesWithThePixelRadialModel) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  // The course applies p_d = (1 + k1 r^2 + k2 r^4)(p - p0) + p0 with r in pixels. Over the
  // image, the converted model must land within the 0.03 px SOURCE.md quotes (0.05 allowed).
  Result<CameraModel> cam =
      loadUzhCalib((dataDir() / kUzh / "K.txt").string(), (dataDir() / kUzh / "D.txt").string(), 752, 480);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  const double k1 = -1.6774e-06, k2 = 2.5847e-12;
  double worst = 0.0;
  // Undistorted pixels out to a radius whose distorted image reaches the corners.
  for (double v = -150.0; v <= 650.0; v += 10.0) {
    for (double u = -250.0; u <= 1000.0; u += 10.0) {
      const double du = u - cam->cx, dv = v - cam->cy;
      const double r2 = du * du + dv * dv;
      if (r2 > 560.0 * 560.0) continue;
      const double s = 1.0 + k1 * r2 + k2 * r2 * r2;
      const Eigen::Vector2d expected(cam->cx + s * du, cam->cy + s * dv);
      Eigen::Vector2d uv;
      ASSERT_TRUE(cam->project({du / cam->fx, dv / cam->fy, 1.0}, &uv));
      worst = std::max(worst, (uv - expected).norm());
    }
  }
  EXPECT_LT(worst, 0.05);
  EXPECT_GT(worst, 0.0);  // fx != fy, so the conversion cannot be exact
  RecordProperty("worst_px", std::to_string(worst));
}

class CalibUzhBad : public CalibFiles {};

TEST_F(CalibUzhBad, MissingFile) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const std::string k = (dataDir() / kUzh / "K.txt").string();
  const std::string d = (dir_ / "D.txt").string();
  Result<CameraModel> cam = loadUzhCalib(k, d, 752, 480);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kNotFound);
  EXPECT_TRUE(contains(cam.status().message(), d)) << cam.status().message();
}

TEST_F(CalibUzhBad, WrongNumberOfCoefficients) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const std::string k = (dataDir() / kUzh / "K.txt").string();
  const std::string d = write("D.txt", "-1.6774e-06 2.5847e-12 1e-18\n");
  Result<CameraModel> cam = loadUzhCalib(k, d, 752, 480);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(cam.status().message(), d)) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "has 3 numbers")) << cam.status().message();
}

TEST_F(CalibUzhBad, NonPositiveFocalLengthAndSkew) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const std::string d = (dataDir() / kUzh / "D.txt").string();
  const std::string k = write("K.txt", "420.5 0 355.2\n0 -420.6 250.3\n0 0 1\n");
  Result<CameraModel> cam = loadUzhCalib(k, d, 752, 480);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kInvalid);
  EXPECT_TRUE(contains(cam.status().message(), k)) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "fy")) << cam.status().message();

  const std::string k_skew = write("K_skew.txt", "420.5 0 355.2\n0.5 420.6 250.3\n0 0 1\n");
  cam = loadUzhCalib(k_skew, d, 752, 480);
  ASSERT_FALSE(cam.isOk());
  EXPECT_TRUE(contains(cam.status().message(), k_skew + ":2")) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "K[1][0]")) << cam.status().message();
}

TEST_F(CalibUzhBad, NotANumberNamesTheLine) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const std::string d = (dataDir() / kUzh / "D.txt").string();
  const std::string k = write("K.txt", "420.5 0 355.2\n0 420.6 250.3\n0 0 one\n");
  Result<CameraModel> cam = loadUzhCalib(k, d, 752, 480);
  ASSERT_FALSE(cam.isOk());
  EXPECT_EQ(cam.status().code(), Errc::kCorrupt);
  EXPECT_TRUE(contains(cam.status().message(), k + ":3")) << cam.status().message();
  EXPECT_TRUE(contains(cam.status().message(), "'one'")) << cam.status().message();
}

// ---- flyvo camera YAML -------------------------------------------------------------------

class CalibCameraYaml : public CalibFiles {};

void expectSameCalibration(const CameraCalibration& a, const CameraCalibration& b) {
  EXPECT_EQ(a.camera.width, b.camera.width);
  EXPECT_EQ(a.camera.height, b.camera.height);
  EXPECT_EQ(a.camera.distortion, b.camera.distortion);
  // Written with 17 significant digits: the doubles come back bit for bit.
  EXPECT_EQ(a.camera.fx, b.camera.fx);
  EXPECT_EQ(a.camera.fy, b.camera.fy);
  EXPECT_EQ(a.camera.cx, b.camera.cx);
  EXPECT_EQ(a.camera.cy, b.camera.cy);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(a.camera.d[i], b.camera.d[i]) << "d[" << i << "]";
  EXPECT_EQ(a.rate_hz, b.rate_hz);
  EXPECT_EQ(a.has_T_imu_cam, b.has_T_imu_cam);
  EXPECT_LT((a.T_imu_cam.matrix() - b.T_imu_cam.matrix()).cwiseAbs().maxCoeff(), 1e-15);
}

TEST_F(CalibCameraYaml, RoundTripsEuroc) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  Result<CameraCalibration> euroc = loadEurocSensorYaml((dataDir() / kEuroc).string());
  ASSERT_TRUE(euroc.isOk()) << euroc.status().toString();
  const std::string path = (dir_ / "cam.yaml").string();
  ASSERT_TRUE(saveCameraYaml(path, *euroc).isOk());
  Result<CameraCalibration> back = loadCameraYaml(path);
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  expectSameCalibration(*euroc, *back);
  expectEurocCam0(*back);
}

TEST_F(CalibCameraYaml, RoundTripsEveryModel) {
  CameraCalibration fisheye;
  fisheye.camera = testsupport::tumviFisheyeCam();
  fisheye.rate_hz = 1.0 / 3.0;
  fisheye.has_T_imu_cam = true;
  Vector6d xi;
  xi << 0.1, -0.2, 0.05, 0.3, -1.2, 2.0;
  fisheye.T_imu_cam = SE3::exp(xi);

  CameraCalibration pinhole;
  pinhole.camera = testsupport::kittiP0Cam();

  CameraCalibration fov;
  fov.camera = testsupport::tumMonoFovCam();

  for (const CameraCalibration& c : {fisheye, pinhole, fov}) {
    const std::string path = (dir_ / "cam.yaml").string();
    ASSERT_TRUE(saveCameraYaml(path, c).isOk());
    Result<CameraCalibration> back = loadCameraYaml(path);
    ASSERT_TRUE(back.isOk()) << back.status().toString() << "\n" << testsupport::readFile(path);
    expectSameCalibration(c, *back);
  }
}

TEST_F(CalibCameraYaml, RefusesToSaveAnInvalidCamera) {
  CameraCalibration c;
  c.camera.width = 100;
  c.camera.height = 100;
  c.camera.fx = -1.0;
  c.camera.fy = 1.0;
  c.camera.cx = 50.0;
  c.camera.cy = 50.0;
  const std::string path = (dir_ / "cam.yaml").string();
  const Status s = saveCameraYaml(path, c);
  EXPECT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message(), "fx")) << s.message();
  EXPECT_FALSE(fs::exists(path));
}

TEST_F(CalibCameraYaml, MissingKeyAndBadValues) {
  const std::string good =
      "%YAML:1.0\n---\nwidth: 640\nheight: 480\ncamera_model: pinhole\n"
      "distortion_model: equidistant\nintrinsics: [300.0, 301.0, 320.5, 240.5]\n"
      "distortion_coefficients: [0.01, -0.002, 0.0003, -0.00004]\n";
  {
    const std::string path = write("good.yaml", good);
    Result<CameraCalibration> c = loadCameraYaml(path);
    ASSERT_TRUE(c.isOk()) << c.status().toString();
    EXPECT_EQ(c->camera.distortion, DistortionModel::kEquidistant);
    EXPECT_EQ(c->camera.d[3], -0.00004);
    EXPECT_FALSE(c->has_T_imu_cam);
    EXPECT_EQ(c->rate_hz, 0.0);
  }
  struct Case {
    std::string from, to;
    Errc code;
    std::string key;
  };
  const Case cases[] = {
      {"height: 480\n", "", Errc::kNotFound, "'height'"},
      {"width: 640", "width: 640.5", Errc::kCorrupt, "'width'"},
      {"[300.0,", "[-300.0,", Errc::kInvalid, "fx"},
      {"equidistant", "kannala", Errc::kUnsupported, "'distortion_model'"},
      {", -0.00004]", "]", Errc::kInvalid, "'distortion_coefficients'"},
      {"distortion_coefficients: [0.01, -0.002, 0.0003, -0.00004]\n", "", Errc::kNotFound, "'distortion_coefficients'"},
  };
  for (const Case& k : cases) {
    const std::string path = write("bad.yaml", replaced(good, k.from, k.to));
    Result<CameraCalibration> c = loadCameraYaml(path);
    ASSERT_FALSE(c.isOk()) << k.from << " -> " << k.to;
    EXPECT_EQ(c.status().code(), k.code) << c.status().toString();
    EXPECT_TRUE(contains(c.status().message(), path)) << c.status().message();
    EXPECT_TRUE(contains(c.status().message(), k.key)) << c.status().message();
  }
}

// ---- image size check --------------------------------------------------------------------

// ---- TUM monoVO / DSO camera.txt ----------------------------------------------------------

using CalibTumMono = CalibFiles;

TEST_F(CalibTumMono, ReadsTheReleaseFormatWithRelativeIntrinsics) {
  // TUM monoVO sequence_01's camera.txt: five bare numbers (FOV), relative to 1280x1024.
  const std::string path = write("camera.txt",
                                 "0.349153000000000\t0.436593000000000\t0.493140000000000\t0.499021000000000\t0."
                                 "933271000000000\n1280 1024\ncrop\n640 480\n");
  Result<CameraModel> cam = loadTumMonoCamera(path);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  EXPECT_EQ(cam->distortion, DistortionModel::kFov);
  EXPECT_EQ(cam->width, 1280);
  EXPECT_EQ(cam->height, 1024);
  EXPECT_DOUBLE_EQ(cam->fx, 0.349153 * 1280);
  EXPECT_DOUBLE_EQ(cam->fy, 0.436593 * 1024);
  EXPECT_DOUBLE_EQ(cam->cx, 0.493140 * 1280 - 0.5);
  EXPECT_DOUBLE_EQ(cam->cy, 0.499021 * 1024 - 0.5);
  EXPECT_DOUBLE_EQ(cam->d[0], 0.933271);
}

TEST_F(CalibTumMono, ReadsNamedModelsInPixels) {
  Result<CameraModel> radtan = loadTumMonoCamera(write("radtan.txt",
                                                       "RadTan 458.654 457.296 367.215 248.375 -0.28340811 0.07395907 "
                                                       "0.00019359 1.76187114e-05\n752 480\nnone\n752 480\n"));
  ASSERT_TRUE(radtan.isOk()) << radtan.status().toString();
  EXPECT_EQ(radtan->distortion, DistortionModel::kRadTan);
  EXPECT_DOUBLE_EQ(radtan->fx, 458.654);
  EXPECT_DOUBLE_EQ(radtan->cx, 367.215);
  EXPECT_DOUBLE_EQ(radtan->d[3], 1.76187114e-05);
  Result<CameraModel> equi = loadTumMonoCamera(
      write("equi.txt", "EquiDistant 190.97 190.97 254.93 256.89 0.0034 0.0007 -0.0020 0.0002\n512 512\n"));
  ASSERT_TRUE(equi.isOk()) << equi.status().toString();
  EXPECT_EQ(equi->distortion, DistortionModel::kEquidistant);
  EXPECT_DOUBLE_EQ(equi->d[2], -0.0020);
  Result<CameraModel> pinhole =
      loadTumMonoCamera(write("pin.txt", "Pinhole 707.09 707.09 601.88 183.11 0\n1226 370\n"));
  ASSERT_TRUE(pinhole.isOk()) << pinhole.status().toString();
  EXPECT_EQ(pinhole->distortion, DistortionModel::kNone);
}

TEST_F(CalibTumMono, BadFilesNameTheLine) {
  struct Case {
    const char* text;
    const char* expect;
  };
  const Case cases[] = {
      {"", "empty"},
      {"0.3 0.4 0.5 0.5 0.9\n", ":2: missing the image size"},
      {"Kalibr 1 2 3 4 5\n640 480\n", ":1: camera model 'Kalibr' is unknown"},
      {"RadTan 458 457 367 248 -0.28\n752 480\n", ":1: RadTan takes 8 numbers, found 5"},
      {"0.3 0.4 0.5\n640 480\n", ":1: 3 numbers without a model name"},
      {"FOV 300 300 320 x 0.9\n640 480\n", ":1: 'x' is not a number"},
      {"FOV 300 300 320 240 0.9\n640\n", ":2: expected the image size"},
      {"FOV 300 300 320 240 3.5\n640 480\n", "omega"},
      {"Pinhole 300 300 320 240 0.1\n640 480\n", "fifth number must be 0"},
  };
  for (const Case& c : cases) {
    const std::string path = write("camera.txt", c.text);
    Result<CameraModel> cam = loadTumMonoCamera(path);
    ASSERT_FALSE(cam.isOk()) << c.text;
    EXPECT_TRUE(contains(cam.status().message(), c.expect)) << c.text << " -> " << cam.status().message();
    EXPECT_TRUE(contains(cam.status().message(), path)) << cam.status().message();
  }
  Result<CameraModel> missing = loadTumMonoCamera((dir_ / "nope.txt").string());
  ASSERT_FALSE(missing.isOk());
  EXPECT_TRUE(contains(missing.status().message(), "nope.txt")) << missing.status().message();
}

TEST(CalibCheckImageSize, NamesTheImageAndBothSizes) {
  CameraModel cam;
  cam.width = 752;
  cam.height = 480;
  EXPECT_TRUE(checkImageSize(cam, 752, 480, "img.png").isOk());

  Status s = checkImageSize(cam, 640, 480, "seq/cam0/data/123.png");
  ASSERT_FALSE(s.isOk());
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_TRUE(contains(s.message(), "seq/cam0/data/123.png")) << s.message();
  EXPECT_TRUE(contains(s.message(), "640x480")) << s.message();
  EXPECT_TRUE(contains(s.message(), "752x480")) << s.message();

  s = checkImageSize(cam, 376, 240, "half.png");
  ASSERT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message(), "scaled")) << s.message();
}

TEST(CalibCheckImageSize, CatchesKittiCalibrationOnEurocImages) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  Result<CameraModel> kitti = loadKittiCalib((dataDir() / kKitti).string(), "P0", 1226, 370);
  ASSERT_TRUE(kitti.isOk()) << kitti.status().toString();
  const fs::path img = dataDir() / "euroc_v1_01_easy_micro" / "mav0" / "cam0" / "data" / "1403715273262142976.png";
  const cv::Mat m = cv::imread(img.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(m.empty()) << img;
  const Status s = checkImageSize(*kitti, m.cols, m.rows, img.string());
  EXPECT_FALSE(s.isOk());
  EXPECT_TRUE(contains(s.message(), img.string())) << s.message();
}

TEST(CalibDistortionNames, ParsesKalibrAndRosNames) {
  EXPECT_EQ(*parseDistortionModel("radtan"), DistortionModel::kRadTan);
  EXPECT_EQ(*parseDistortionModel("radial-tangential"), DistortionModel::kRadTan);
  EXPECT_EQ(*parseDistortionModel("plumb_bob"), DistortionModel::kRadTan);
  EXPECT_EQ(*parseDistortionModel("equidistant"), DistortionModel::kEquidistant);
  EXPECT_EQ(*parseDistortionModel("none"), DistortionModel::kNone);
  EXPECT_EQ(*parseDistortionModel("fov"), DistortionModel::kFov);
  Result<DistortionModel> bad = parseDistortionModel("double-sphere");
  ASSERT_FALSE(bad.isOk());
  EXPECT_EQ(bad.status().code(), Errc::kUnsupported);
  EXPECT_TRUE(contains(bad.status().message(), "'double-sphere'"));
  // Every name the writer uses must parse back.
  for (DistortionModel m :
       {DistortionModel::kNone, DistortionModel::kRadTan, DistortionModel::kEquidistant, DistortionModel::kFov}) {
    Result<DistortionModel> r = parseDistortionModel(distortionModelName(m));
    ASSERT_TRUE(r.isOk());
    EXPECT_EQ(*r, m);
  }
}

}  // namespace
}  // namespace flyvo
