// flyvo-eval end to end: real ground-truth files in, the three report files out, and clear
// errors for bad input.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "binary_command.h"
#include "data.h"
#include "eval_test_util.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/eval/eval.h"
#include "flyvo/io/trajectory_io.h"
#include "temp_dir.h"

namespace flyvo::eval {
namespace {

namespace fs = std::filesystem;
using testing::dataPath;

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

class EvalCli : public testsupport::TempDirTest {
 protected:
  RunResult run(const std::vector<std::string>& args) const {
    std::string cmd = testsupport::binaryCommand(FLYVO_EVAL_EXE);
    for (const std::string& a : args) cmd += " '" + a + "'";
    const fs::path log = dir_ / "output.txt";
    cmd += " > '" + log.string() + "' 2>&1";
    RunResult r;
    const int status = std::system(cmd.c_str());
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.output = testsupport::readFile(log);
    return r;
  }

  // The KITTI 07 excerpt's first 160 poses as a monocular-like estimate: a fifth of the size,
  // turned and moved, with 0.25 m RMS of position noise that no alignment can remove.
  std::string writeKittiEstimate(double sigma, std::int64_t shift_ns = 0, std::size_t count = 160) {
    const std::string root = dataPath("kitti_odometry_07_first160");
    io::TrajectoryReadOptions read;
    read.kitti_times_path = root + "/times.txt";
    Result<Trajectory> full = io::readKittiPoses(root + "/poses/07.txt", read);
    EXPECT_TRUE(full.isOk()) << full.status().toString();
    if (!full) return "";
    const Trajectory gt(full->begin(), full->begin() + 160);
    std::vector<Eigen::Vector3d> p;
    for (const StampedPose& s : gt) p.push_back(s.T_w_c.translation());
    const auto noise = testing::alignmentFreeNoise(p, sigma, true, 5);
    const Sim3Transform S = testing::makeSim3({0.1, 0.7, -0.2}, {2.0, 1.0, -4.0}, 5.0);
    Trajectory est;
    for (std::size_t i = 0; i < count; ++i) {
      SE3 T = gt[i].T_w_c;
      T.translation() += noise[i];
      est.push_back({gt[i].t_ns + shift_ns, testing::applyInverse(S, T)});
    }
    const std::string path = (dir_ / "estimate.tum").string();
    const Status s = io::writeTum(path, est);
    EXPECT_TRUE(s.isOk()) << s.toString();
    return path;
  }

  static std::string kittiGroundTruth() { return dataPath("kitti_odometry_07_first160/poses/07.txt"); }
};

// The number after "key": in a JSON text, NaN when the key is missing or not a number.
double jsonNumber(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return std::nan("");
  const char* start = json.c_str() + at + key.size() + 3;
  char* end = nullptr;
  const double v = std::strtod(start, &end);
  return end == start ? std::nan("") : v;
}

TEST_F(EvalCli, KittiSim3WritesAllThreeFiles) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const double sigma = 0.25;
  const std::string est = writeKittiEstimate(sigma);
  ASSERT_FALSE(est.empty());
  const fs::path out = dir_ / "out";
  // times.txt is found beside the poses folder, as the KITTI layout has it.
  const RunResult r =
      run({"--estimate", est, "--groundtruth", kittiGroundTruth(), "--align", "sim3", "--out", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("ATE RMSE"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("KITTI poses"), std::string::npos) << r.output;

  const std::string json = testsupport::readFile(out / "metrics.json");
  for (const char* key :
       {"frames", "matched", "scale", "ate_rmse_m", "ate_mean_m", "ate_median_m", "ate_max_m", "ate_std_m",
        "path_length_m", "ate_percent_of_path", "rpe_trans_mean_percent", "rpe_rot_mean_deg_per_m",
        "rpe_frame_trans_rmse_m", "rpe_frame_rot_rmse_deg", "scale_drift_percent", "ate_rot_rmse_deg"}) {
    EXPECT_FALSE(std::isnan(jsonNumber(json, key))) << key << " missing or not a number in\n" << json;
  }
  EXPECT_NE(json.find("\"alignment\": {"), std::string::npos) << json;
  EXPECT_NE(json.find("\"mode\": \"sim3\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"rpe_lengths\": ["), std::string::npos) << json;
  EXPECT_EQ(jsonNumber(json, "frames"), 160.0);
  EXPECT_EQ(jsonNumber(json, "matched"), 160.0);
  EXPECT_NEAR(jsonNumber(json, "ate_rmse_m"), sigma, 0.01 * sigma);
  EXPECT_NEAR(jsonNumber(json, "scale"), 5.0, 5e-3);
  // Brackets and braces balance (the file is hand-written).
  int depth = 0;
  for (char c : json) depth += (c == '{' || c == '[') ? 1 : (c == '}' || c == ']') ? -1 : 0;
  EXPECT_EQ(depth, 0);

  std::ifstream csv(out / "errors.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "t_ns,t_s,position_error_m,rotation_error_deg,est_x_m,est_y_m,est_z_m,gt_x_m,gt_y_m,"
            "gt_z_m");
  int rows = 0;
  double sum_sq = 0.0;
  for (std::string line; std::getline(csv, line);) {
    ++rows;
    std::stringstream ss(line);
    std::string field;
    std::vector<double> v;
    while (std::getline(ss, field, ',')) v.push_back(std::strtod(field.c_str(), nullptr));
    ASSERT_EQ(v.size(), 10u) << line;
    sum_sq += v[2] * v[2];
    // The position error column is the distance between the two xyz triples.
    EXPECT_NEAR(v[2], std::hypot(v[4] - v[7], v[5] - v[8], v[6] - v[9]), 1e-6) << line;
  }
  EXPECT_EQ(rows, 160);
  EXPECT_NEAR(std::sqrt(sum_sq / rows), sigma, 0.01 * sigma);

  const cv::Mat png = cv::imread((out / "plot.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(png.empty());
  EXPECT_GE(png.cols, 1000);
  EXPECT_GE(png.rows, 600);
}

TEST_F(EvalCli, EurocBodyToCamConvertsTheGroundTruth) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  // The estimate is the camera trajectory T_w_b * T_BS; only with --body-to-cam does the
  // ground truth describe the same frame, so only then is the error zero.
  const std::string root = dataPath("euroc_v1_01_easy_micro");
  const std::string yaml = root + "/mav0/cam0/sensor.yaml";
  const std::string gt = root + "/groundtruth/V1_01_easy.csv";
  Result<CameraCalibration> calib = loadEurocSensorYaml(yaml);
  ASSERT_TRUE(calib.isOk()) << calib.status().toString();
  io::TrajectoryReadOptions read;
  read.T_imu_cam = calib->T_imu_cam;
  Result<Trajectory> cam = io::readEurocCsv(gt, read);
  ASSERT_TRUE(cam.isOk()) << cam.status().toString();
  const std::string est = (dir_ / "camera.tum").string();
  ASSERT_TRUE(io::writeTum(est, *cam).isOk());

  const fs::path with = dir_ / "with";
  const RunResult a = run({"--estimate", est, "--groundtruth", gt, "--align", "se3", "--body-to-cam", yaml,
                           "--max-dt-ms", "0.001", "--out", with.string()});
  ASSERT_EQ(a.exit_code, 0) << a.output;
  const std::string json_with = testsupport::readFile(with / "metrics.json");
  EXPECT_EQ(jsonNumber(json_with, "matched"), 2895.0);
  EXPECT_LT(jsonNumber(json_with, "ate_max_m"), 1e-6) << json_with;
  EXPECT_LT(jsonNumber(json_with, "ate_rot_max_deg"), 1e-4) << json_with;

  const fs::path without = dir_ / "without";
  const RunResult b = run({"--estimate", est, "--groundtruth", gt, "--align", "se3", "--out", without.string()});
  ASSERT_EQ(b.exit_code, 0) << b.output;
  const std::string json_without = testsupport::readFile(without / "metrics.json");
  EXPECT_GT(jsonNumber(json_without, "ate_rot_min_deg"), 1.0);  // the camera is turned ~90 deg
}

TEST_F(EvalCli, AlignFirstNIsReported) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string est = writeKittiEstimate(0.1);
  ASSERT_FALSE(est.empty());
  const fs::path out = dir_ / "out";
  const RunResult r = run({"--estimate", est, "--groundtruth", kittiGroundTruth(), "--align", "sim3", "--align-first",
                           "40", "--out", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string json = testsupport::readFile(out / "metrics.json");
  EXPECT_EQ(jsonNumber(json, "poses_used"), 40.0);
  EXPECT_NE(r.output.find("the first 40 poses"), std::string::npos) << r.output;
}

TEST_F(EvalCli, MissingFileNamesIt) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string missing = (dir_ / "no_such_estimate.tum").string();
  const RunResult r =
      run({"--estimate", missing, "--groundtruth", kittiGroundTruth(), "--out", (dir_ / "out").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(missing), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "out" / "metrics.json"));
}

TEST_F(EvalCli, NoTimeOverlapGivesBothRanges) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string est = writeKittiEstimate(0.1, 1000'000'000'000LL);  // 1000 s later
  ASSERT_FALSE(est.empty());
  const RunResult r = run({"--estimate", est, "--groundtruth", kittiGroundTruth(), "--out", (dir_ / "out").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("no time overlap"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("estimate covers [1000.000000 s, 1016.5"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ground truth covers [0.000000 s"), std::string::npos) << r.output;
}

TEST_F(EvalCli, TooFewMatches) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string est = writeKittiEstimate(0.1, 0, 6);
  ASSERT_FALSE(est.empty());
  const RunResult r = run({"--estimate", est, "--groundtruth", kittiGroundTruth(), "--out", (dir_ / "out").string()});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("too few matches: 6"), std::string::npos) << r.output;
}

TEST_F(EvalCli, BadCommandLine) {
  RunResult r = run({"--estimate", "a", "--groundtruth", "b", "--out", "c", "--align", "sim4"});
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown alignment 'sim4'"), std::string::npos) << r.output;
  r = run({"--estimate", "a", "--out", "c"});
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--groundtruth is required"), std::string::npos) << r.output;
  r = run({"--estimate", "a", "--groundtruth", "b", "--out", "c", "--max-dt-ms", "ten"});
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("'ten'"), std::string::npos) << r.output;
  r = run({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.output.find("--align-first"), std::string::npos);
}

}  // namespace
}  // namespace flyvo::eval
