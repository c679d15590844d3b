// Writers -> readers: the EuRoC writer read back by the EuRoC reader, and TUM / image-list
// folders assembled with the TUM writer and flyvo's camera YAML.

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

#include "data.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/io/euroc_writer.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/io/trajectory_io.h"
#include "replay_test_util.h"

namespace flyvo::hal {
namespace {

namespace fs = std::filesystem;

class ReplayRoundTrip : public test::TempDirTest {
 protected:
  void SetUp() override {
    FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
    TempDirTest::SetUp();
    Result<Dataset> d = openDataset(test::eurocDir());
    ASSERT_TRUE(d.isOk()) << d.status().toString();
    source_ = std::move(*d);
    images_.resize(kFrames);
    for (std::size_t i = 0; i < kFrames; ++i) ASSERT_TRUE(loadFrame(source_, i * 7, &images_[i]).isOk());
  }

  static SE3 bodyPose(std::size_t i) {
    Vector6d xi;
    xi << 0.1 * static_cast<double>(i), 0.5, -0.2 * static_cast<double>(i), 0.01 * static_cast<double>(i), -0.3, 0.4;
    return SE3::exp(xi);
  }

  // Writes kFrames real images with camera `camera` and body poses, returns the root.
  fs::path writeEuroc(const std::string& name, const CameraModel& camera, const SE3& T_imu_cam) {
    io::EurocWriterOptions options;
    options.root = (dir_ / name).string();
    options.camera = camera;
    options.T_imu_cam = T_imu_cam;
    options.rate_hz = 20.0;
    io::EurocWriter writer;
    EXPECT_TRUE(writer.open(options).isOk());
    for (std::size_t i = 0; i < kFrames; ++i) {
      const std::int64_t t_ns = 1403715273262142976 + 50000001LL * static_cast<std::int64_t>(i);
      EXPECT_TRUE(writer.addFrame(t_ns, images_[i].view().asConst()).isOk());
      EXPECT_TRUE(writer.addGroundTruth(t_ns, bodyPose(i), Eigen::Vector3d(1, 2, 3)).isOk());
    }
    EXPECT_TRUE(writer.close().isOk());
    return dir_ / name;
  }

  static constexpr std::size_t kFrames = 6;
  Dataset source_;
  std::vector<Image8> images_;
};

TEST_F(ReplayRoundTrip, EurocWriterOutputReadsBackExactly) {
  for (DistortionModel model : {DistortionModel::kRadTan, DistortionModel::kNone, DistortionModel::kEquidistant}) {
    CameraModel camera = source_.camera;
    camera.distortion = model;
    if (model == DistortionModel::kNone) camera.d = {};
    if (model == DistortionModel::kEquidistant) camera.d = {0.01, -0.002, 3e-4, -4e-5};
    const SE3 T_imu_cam = source_.T_imu_cam;
    const fs::path root = writeEuroc(std::string("euroc_") + distortionModelName(model), camera, T_imu_cam);

    Result<Dataset> d = openDataset(root.string());
    ASSERT_TRUE(d.isOk()) << d.status().toString();
    EXPECT_EQ(d->format, DatasetFormat::kEuroc);
    ASSERT_EQ(d->frames.size(), kFrames);
    EXPECT_EQ(d->camera.width, camera.width);
    EXPECT_EQ(d->camera.height, camera.height);
    EXPECT_EQ(d->camera.fx, camera.fx);
    EXPECT_EQ(d->camera.fy, camera.fy);
    EXPECT_EQ(d->camera.cx, camera.cx);
    EXPECT_EQ(d->camera.cy, camera.cy);
    EXPECT_EQ(d->camera.distortion, model);
    EXPECT_EQ(d->camera.d, camera.d);
    EXPECT_EQ(d->rate_hz, 20.0);
    EXPECT_LT((d->T_imu_cam.matrix() - T_imu_cam.matrix()).norm(), 1e-15);
    ASSERT_EQ(d->groundtruth.size(), kFrames);
    EXPECT_NE(d->groundtruth_path.find("state_groundtruth_estimate0"), std::string::npos);
    for (std::size_t i = 0; i < kFrames; ++i) {
      EXPECT_EQ(d->frames[i].t_ns, 1403715273262142976 + 50000001LL * static_cast<std::int64_t>(i));
      EXPECT_EQ(d->groundtruth[i].t_ns, d->frames[i].t_ns);
      // The reader turns the body ground truth into the camera pose T_w_b * T_imu_cam.
      const SE3 expected = bodyPose(i) * T_imu_cam;
      EXPECT_LT((d->groundtruth[i].T_w_c.translation() - expected.translation()).norm(), 1e-12);
      EXPECT_LT(d->groundtruth[i].T_w_c.unitQuaternion().angularDistance(expected.unitQuaternion()), 1e-12);
      Image8 image;
      ASSERT_TRUE(loadFrame(*d, i, &image).isOk());
      EXPECT_EQ(0, std::memcmp(image.data(), images_[i].data(), images_[i].width() * images_[i].height()))
          << "frame " << i;
    }
  }
}

TEST_F(ReplayRoundTrip, TumFolderWithCameraYaml) {
  const fs::path root = dir_ / "tum";
  fs::create_directories(root / "rgb");
  std::string rgb = "# color images\n# timestamp filename\n";
  Trajectory gt;
  for (std::size_t i = 0; i < kFrames; ++i) {
    const std::string file = "rgb/" + std::to_string(i) + ".png";
    fs::copy_file(source_.frames[i * 7].image_path, root / file);
    const std::int64_t t_ns = 1305031102175304000 + 33333000LL * static_cast<std::int64_t>(i);
    rgb += io::formatNsAsSeconds(t_ns).substr(0, 17) + " " + file + "\n";  // TUM uses 6 decimals
    gt.push_back({t_ns + 1000, bodyPose(i)});
  }
  test::writeFile(root / "rgb.txt", rgb);
  ASSERT_TRUE(io::writeTum((root / "groundtruth.txt").string(), gt).isOk());
  CameraCalibration calib;
  calib.camera = source_.camera;
  ASSERT_TRUE(saveCameraYaml((root / "camera.yaml").string(), calib).isOk());

  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kTum);
  ASSERT_EQ(d->frames.size(), kFrames);
  EXPECT_EQ(d->frames[1].t_ns, 1305031102208637000);
  EXPECT_EQ(d->camera.fx, source_.camera.fx);
  ASSERT_EQ(d->groundtruth.size(), kFrames);
  // TUM ground truth is already the camera: no T_imu_cam applied.
  EXPECT_LT((d->groundtruth[2].T_w_c.translation() - bodyPose(2).translation()).norm(), 1e-12);
  EXPECT_EQ(groundTruthIndex(*d, 2, 2000), 2);
  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 3, &image).isOk());
  EXPECT_EQ(0, std::memcmp(image.data(), images_[3].data(), images_[3].width() * images_[3].height()));
}

TEST_F(ReplayRoundTrip, TumMonoFolderWithDsoCameraTxt) {
  const fs::path root = dir_ / "sequence_01";
  fs::create_directories(root / "images");
  std::string times;
  char id[16];
  Trajectory gt;
  for (std::size_t i = 0; i < kFrames; ++i) {
    std::snprintf(id, sizeof(id), "%05zu", i);
    if (i != 3) fs::copy_file(source_.frames[i * 7].image_path, root / "images" / (std::string(id) + ".png"));
    const std::int64_t t_ns = 1'437'037'880'000'000'000 + 50'000'000LL * static_cast<std::int64_t>(i);
    times += std::string(id) + " " + io::formatNsAsSeconds(t_ns) + " 16.3\n";
    if (i < 2) gt.push_back({t_ns, bodyPose(i)});  // the release covers only the start and the end
  }
  test::writeFile(root / "times.txt", times);
  ASSERT_TRUE(io::writeTum((root / "groundtruthSync.txt").string(), gt).isOk());
  const CameraModel& c = source_.camera;
  char camera[256];
  std::snprintf(camera, sizeof(camera),
                "RadTan %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n%d %d\ncrop\n640 480\n", c.fx, c.fy, c.cx,
                c.cy, c.d[0], c.d[1], c.d[2], c.d[3], c.width, c.height);
  test::writeFile(root / "camera.txt", camera);

  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kTumMono);
  ASSERT_EQ(d->frames.size(), kFrames);
  EXPECT_EQ(d->frames[1].t_ns - d->frames[0].t_ns, 50'000'000);
  EXPECT_EQ(d->camera.distortion, DistortionModel::kRadTan);
  EXPECT_EQ(d->camera.d[1], c.d[1]);
  ASSERT_EQ(d->groundtruth.size(), 2u);
  bool warned_gap = false, warned_span = false;
  for (const std::string& w : d->warnings) {
    warned_gap = warned_gap || w.find("00003.png") != std::string::npos;
    warned_span = warned_span || w.find("spans 2 of 6") != std::string::npos;
  }
  EXPECT_TRUE(warned_gap);
  EXPECT_TRUE(warned_span);
  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 2, &image).isOk());
  EXPECT_EQ(0, std::memcmp(image.data(), images_[2].data(), images_[2].width() * images_[2].height()));
  const Status gap = loadFrame(*d, 3, &image);
  EXPECT_EQ(gap.code(), Errc::kNotFound);
  EXPECT_NE(gap.message().find("00003.png"), std::string::npos) << gap.message();

  // As released, the images are still zipped: say what to do.
  fs::rename(root / "images", root / "images_unpacked");
  test::writeFile(root / "images.zip", "PK");
  Result<Dataset> zipped = openDataset(root.string());
  ASSERT_FALSE(zipped.isOk());
  EXPECT_NE(zipped.status().message().find("unzip"), std::string::npos) << zipped.status().message();
}

TEST_F(ReplayRoundTrip, ImageListWithCameraOptionAndBodyGroundTruth) {
  fs::create_directories(dir_ / "list" / "frames");
  std::string list;
  Trajectory gt;
  for (std::size_t i = 0; i < kFrames; ++i) {
    const fs::path file = dir_ / "list" / "frames" / (std::to_string(i) + ".png");
    fs::copy_file(source_.frames[i].image_path, file);
    list += std::to_string(source_.frames[i].t_ns) + " " +
            (i % 2 == 0 ? file.string() : "frames/" + file.filename().string()) + "\n";
    gt.push_back({source_.frames[i].t_ns, bodyPose(i)});
  }
  test::writeFile(dir_ / "list" / "images.txt", list);
  ASSERT_TRUE(io::writeTum((dir_ / "gt.txt").string(), gt).isOk());
  CameraCalibration calib;
  calib.camera = source_.camera;
  calib.T_imu_cam = source_.T_imu_cam;
  calib.has_T_imu_cam = true;
  ASSERT_TRUE(saveCameraYaml((dir_ / "cam.yaml").string(), calib).isOk());

  DatasetOptions options;
  options.camera_yaml_path = (dir_ / "cam.yaml").string();
  options.groundtruth_path = (dir_ / "gt.txt").string();
  options.groundtruth_frame = GroundTruthFrame::kBody;
  Result<Dataset> d = openDataset((dir_ / "list" / "images.txt").string(), options);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_EQ(d->format, DatasetFormat::kImageList);
  ASSERT_EQ(d->frames.size(), kFrames);
  EXPECT_EQ(d->frames[3].t_ns, source_.frames[3].t_ns);  // integer = ns
  const SE3 expected = bodyPose(4) * source_.T_imu_cam;
  EXPECT_LT((d->groundtruth[4].T_w_c.translation() - expected.translation()).norm(), 1e-9);
  Image8 image;
  ASSERT_TRUE(loadFrame(*d, 5, &image).isOk());  // relative path, resolved from the list's folder

  // An EuRoC sensor.yaml serves as the camera file too.
  options.camera_yaml_path = test::eurocDir() + "/mav0/cam0/sensor.yaml";
  Result<Dataset> with_sensor_yaml = openDataset((dir_ / "list" / "images.txt").string(), options);
  ASSERT_TRUE(with_sensor_yaml.isOk()) << with_sensor_yaml.status().toString();
  EXPECT_EQ(with_sensor_yaml->camera.fx, 458.654);
  EXPECT_DOUBLE_EQ(with_sensor_yaml->rate_hz, 20.0);

  // A camera file that is neither reports the flyvo loader's complaint, naming the file.
  test::writeFile(dir_ / "bad_cam.yaml", "%YAML:1.0\nfoo: 1\n");
  options.camera_yaml_path = (dir_ / "bad_cam.yaml").string();
  Result<Dataset> bad = openDataset((dir_ / "list" / "images.txt").string(), options);
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find(options.camera_yaml_path), std::string::npos) << bad.status().message();
}

TEST_F(ReplayRoundTrip, EurocViconGroundTruthUsesMarkerExtrinsics) {
  const fs::path root = makeEurocCopy("vicon", 4);
  // vicon0 tracks a marker frame s with T_BS = T_b_s; the reader must give T_w_s * T_b_s^-1 * T_imu_cam.
  const SE3 T_b_s(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX())), Eigen::Vector3d(0.2, 0, -0.1));
  const Eigen::Matrix4d M = T_b_s.matrix();
  std::string yaml = "%YAML:1.0\nsensor_type: visual-inertial\nT_BS:\n  cols: 4\n  rows: 4\n  data: [";
  for (int k = 0; k < 16; ++k) yaml += (k > 0 ? ", " : "") + std::to_string(M(k / 4, k % 4));
  yaml += "]\n";
  test::writeFile(root / "mav0" / "vicon0" / "sensor.yaml", yaml);
  std::string csv = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n";
  for (std::size_t i = 0; i < 4; ++i) {
    const SE3 T_w_s = bodyPose(i);
    const Eigen::Quaterniond& q = T_w_s.unitQuaternion();
    char line[256];
    std::snprintf(line, sizeof(line), "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                  static_cast<long long>(source_.frames[i].t_ns), T_w_s.translation().x(), T_w_s.translation().y(),
                  T_w_s.translation().z(), q.w(), q.x(), q.y(), q.z());
    csv += line;
  }
  test::writeFile(root / "mav0" / "vicon0" / "data.csv", csv);

  Result<Dataset> d = openDataset(root.string());
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_NE(d->groundtruth_path.find("vicon0"), std::string::npos) << d->groundtruth_path;
  ASSERT_EQ(d->groundtruth.size(), 4u);
  // std::to_string keeps 6 decimals of T_BS, hence the loose tolerance.
  Eigen::Matrix4d M6;
  for (int k = 0; k < 16; ++k) M6(k / 4, k % 4) = std::stod(std::to_string(M(k / 4, k % 4)));
  const SE3 expected = bodyPose(3) * SE3(M6).inverse() * source_.T_imu_cam;
  EXPECT_LT((d->groundtruth[3].T_w_c.translation() - expected.translation()).norm(), 1e-5);
  EXPECT_LT(d->groundtruth[3].T_w_c.unitQuaternion().angularDistance(expected.unitQuaternion()), 1e-5);
  // And it differs from ignoring the marker extrinsics by far more than that.
  const SE3 naive = bodyPose(3) * source_.T_imu_cam;
  EXPECT_GT((d->groundtruth[3].T_w_c.translation() - naive.translation()).norm(), 0.05);
}

}  // namespace
}  // namespace flyvo::hal
