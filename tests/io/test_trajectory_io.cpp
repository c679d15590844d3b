// Trajectory readers and the TUM writer: round trips, the shared real files, and bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include "data.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/io/trajectory_io.h"
#include "temp_dir.h"

namespace flyvo::io {
namespace {

namespace fs = std::filesystem;

using testsupport::dataPath;

using IoTrajectory = testsupport::TempDirTest;

TEST(IoTextParse, SecondsToNsIsExactForLongDecimals) {
  std::int64_t t_ns = 0;
  ASSERT_TRUE(parseSecondsToNs("1403715273.262142976", &t_ns));
  EXPECT_EQ(t_ns, 1403715273262142976);
  ASSERT_TRUE(parseSecondsToNs("1403715273.26214", &t_ns));
  EXPECT_EQ(t_ns, 1403715273262140000);
  ASSERT_TRUE(parseSecondsToNs("1.038752e-01", &t_ns));
  EXPECT_EQ(t_ns, 103875200);
  ASSERT_TRUE(parseSecondsToNs("-0.5", &t_ns));
  EXPECT_EQ(t_ns, -500000000);
  EXPECT_FALSE(parseSecondsToNs("12a", &t_ns));
  EXPECT_FALSE(parseSecondsToNs("", &t_ns));
  EXPECT_EQ(formatNsAsSeconds(1403715273262142976), "1403715273.262142976");
  EXPECT_EQ(formatNsAsSeconds(-5), "-0.000000005");
}

TEST(IoTextParse, SplitFieldsHandlesCommasAndSpaces) {
  std::vector<std::string_view> f;
  splitFields("  1, 2 ,3\t4  ", &f);
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0], "1");
  EXPECT_EQ(f[3], "4");
  splitFields("1,,2", &f);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_TRUE(f[1].empty());
}

TEST_F(IoTrajectory, TumRoundTripKeepsNanosecondsAndPoses) {
  Trajectory in;
  for (int i = 0; i < 50; ++i) {
    Vector6d xi;
    xi << 0.1 * i, -0.3 * i, 1.0 + 0.01 * i, 0.02 * i, -0.5 + 0.03 * i, 0.7;
    in.push_back({1403715273262142976 + 50000000LL * i + (i % 7), SE3::exp(xi)});
  }
  const std::string path = (dir_ / "traj.txt").string();
  ASSERT_TRUE(writeTum(path, in).isOk());
  Result<Trajectory> out = readTum(path);
  ASSERT_TRUE(out.isOk()) << out.status().toString();
  ASSERT_EQ(out->size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ((*out)[i].t_ns, in[i].t_ns) << "pose " << i;
    EXPECT_LT(((*out)[i].T_w_c.translation() - in[i].T_w_c.translation()).norm(), 1e-12);
    EXPECT_LT((*out)[i].T_w_c.unitQuaternion().angularDistance(in[i].T_w_c.unitQuaternion()), 1e-9);
  }
  // The same file must be detected as TUM.
  Result<TrajectoryFormat> format = detectTrajectoryFormat(path);
  ASSERT_TRUE(format.isOk());
  EXPECT_EQ(*format, TrajectoryFormat::kTum);
}

TEST_F(IoTrajectory, EurocCsvOpenVinsLayoutFromSharedData) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const std::string path = dataPath("euroc_v1_01_easy_micro/groundtruth/V1_01_easy.csv");
  Result<Trajectory> gt = readTrajectoryAuto(path);
  ASSERT_TRUE(gt.isOk()) << gt.status().toString();
  ASSERT_EQ(gt->size(), 2895u);
  EXPECT_EQ(gt->front().t_ns, 1403715273262142976);
  EXPECT_EQ(gt->back().t_ns, 1403715417962142976);
  // First row: px,py,pz = 0.878895,2.1834,0.948427; qw,qx,qy,qz = 0.069433,-0.824237,-0.106942,-0.551702.
  EXPECT_NEAR(gt->front().T_w_c.translation().x(), 0.878895, 1e-12);
  EXPECT_NEAR(gt->front().T_w_c.translation().y(), 2.1834, 1e-12);
  const Eigen::Quaterniond q(0.069433, -0.824237, -0.106942, -0.551702);
  EXPECT_LT(gt->front().T_w_c.unitQuaternion().angularDistance(q.normalized()), 1e-9);

  // The TUM copy of the same trajectory agrees (its times are rounded to 10 us).
  Result<Trajectory> tum = readTrajectoryAuto(dataPath("euroc_v1_01_easy_micro/groundtruth/V1_01_easy.txt"));
  ASSERT_TRUE(tum.isOk()) << tum.status().toString();
  ASSERT_EQ(tum->size(), gt->size());
  for (std::size_t i = 0; i < gt->size(); i += 97) {
    EXPECT_LE(std::llabs((*tum)[i].t_ns - (*gt)[i].t_ns), 10000) << i;
    EXPECT_LT(((*tum)[i].T_w_c.translation() - (*gt)[i].T_w_c.translation()).norm(), 1e-5) << i;
  }
}

TEST_F(IoTrajectory, EurocCsvAslLayoutAndBodyToCamera) {
  const std::string path =
      write("gt.csv",
            "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v\r\n"
            "1000,1,2,3,1,0,0,0,0,0,0\r\n"
            "2000,1,2,4,0.7071067811865476,0,0,0.7071067811865476,0,0,0\r\n");
  // Camera 0.1 m ahead along body x, rotated 90 deg about body z.
  const SE3 T_imu_cam(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                      Eigen::Vector3d(0.1, 0.0, 0.0));
  TrajectoryReadOptions options;
  options.T_imu_cam = T_imu_cam;
  Result<Trajectory> traj = readTrajectoryAuto(path, options);
  ASSERT_TRUE(traj.isOk()) << traj.status().toString();
  ASSERT_EQ(traj->size(), 2u);
  EXPECT_EQ((*traj)[1].t_ns, 2000);
  // Body at (1,2,4) yawed 90 deg: the camera offset along body x lands along world +y.
  EXPECT_LT(((*traj)[1].T_w_c.translation() - Eigen::Vector3d(1.0, 2.1, 4.0)).norm(), 1e-12);
  EXPECT_NEAR(std::fabs((*traj)[1].T_w_c.unitQuaternion().w()), std::cos(M_PI / 2), 1e-12);
}

TEST_F(IoTrajectory, KittiPosesFromSharedData) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string root = dataPath("kitti_odometry_07_first160");
  Result<Trajectory> traj = readTrajectoryAuto(root + "/poses/07.txt");  // finds ../times.txt
  ASSERT_TRUE(traj.isOk()) << traj.status().toString();
  ASSERT_EQ(traj->size(), 1101u);
  EXPECT_EQ((*traj)[0].t_ns, 0);
  EXPECT_EQ((*traj)[159].t_ns, 16533760000);  // times.txt line 160: 1.653376e+01
  const Eigen::Vector3d p159 = (*traj)[159].T_w_c.translation();
  EXPECT_NEAR(p159.x(), -76.96, 0.01);
  EXPECT_NEAR(p159.y(), 0.94, 0.01);
  EXPECT_NEAR(p159.z(), 15.69, 0.01);
  EXPECT_LT((*traj)[0].T_w_c.log().norm(), 1e-9);  // line 1 is the identity
}

TEST_F(IoTrajectory, UzhVamrPosesAreInvertedToCameraToWorld) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const std::string path = dataPath("uzh_vamr_ex1_checkerboard_first400/poses.txt");
  TrajectoryReadOptions options;
  options.vamr_rate_hz = 20.0;
  Result<Trajectory> traj = readTrajectoryAuto(path, options);
  ASSERT_TRUE(traj.isOk()) << traj.status().toString();
  ASSERT_EQ(traj->size(), 736u);
  EXPECT_EQ((*traj)[0].t_ns, 0);
  EXPECT_EQ((*traj)[2].t_ns, 100000000);
  // Line 1: w = (-0.372483192214, 0.0397022486165, 0.0650393402332), t = (-0.107035863625,
  // -0.147065242923, 0.398512498053); the centre is -R^T t.
  const Eigen::Vector3d w(-0.372483192214, 0.0397022486165, 0.0650393402332);
  const Eigen::Vector3d t(-0.107035863625, -0.147065242923, 0.398512498053);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  const Eigen::Vector3d centre = -R.transpose() * t;
  EXPECT_LT(((*traj)[0].T_w_c.translation() - centre).norm(), 1e-12);
  // The camera sits 0.28..0.41 m in front of the board, at negative world z.
  EXPECT_LT(centre.z(), -0.25);
  EXPECT_GT(centre.z(), -0.45);
  // A world point maps into the camera as R p + t.
  const Eigen::Vector3d p_w(0.04, 0.08, 0.0);
  EXPECT_LT(((*traj)[0].T_w_c.inverse() * p_w - (R * p_w + t)).norm(), 1e-12);
}

TEST_F(IoTrajectory, MissingFileNamesThePath) {
  const std::string path = (dir_ / "nope.txt").string();
  Result<Trajectory> traj = readTrajectoryAuto(path);
  ASSERT_FALSE(traj.isOk());
  EXPECT_EQ(traj.status().code(), Errc::kNotFound);
  EXPECT_NE(traj.status().message().find(path), std::string::npos) << traj.status().message();
}

TEST_F(IoTrajectory, EmptyFileIsAnErrorThatSaysSo) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  for (const char* text : {"", "# timestamp tx ty tz qx qy qz qw\n\n"}) {
    const std::string path = write("empty.txt", text);
    for (TrajectoryFormat f :
         {TrajectoryFormat::kAuto, TrajectoryFormat::kTum, TrajectoryFormat::kEuroc, TrajectoryFormat::kUzhVamr}) {
      TrajectoryReadOptions options;
      options.format = f;
      Result<Trajectory> traj = readTrajectoryAuto(path, options);
      ASSERT_FALSE(traj.isOk()) << trajectoryFormatName(f);
      EXPECT_NE(traj.status().message().find("empty"), std::string::npos) << traj.status().message();
      EXPECT_NE(traj.status().message().find(path), std::string::npos) << traj.status().message();
    }
  }
}

TEST_F(IoTrajectory, NonMonotonicTimestampsNameTheLine) {
  const std::string path = write("back.txt",
                                 "# header\n"
                                 "1.0 0 0 0 0 0 0 1\n"
                                 "2.0 0 0 0 0 0 0 1\n"
                                 "\n"
                                 "1.5 0 0 0 0 0 0 1\n");
  Result<Trajectory> traj = readTum(path);
  ASSERT_FALSE(traj.isOk());
  EXPECT_EQ(traj.status().code(), Errc::kInvalid);
  EXPECT_NE(traj.status().message().find(path + ":5"), std::string::npos) << traj.status().message();
  EXPECT_NE(traj.status().message().find("line 3"), std::string::npos) << traj.status().message();

  const std::string csv = write("dup.csv", "#t,x,y,z,qw,qx,qy,qz\n5,0,0,0,1,0,0,0\n5,0,0,0,1,0,0,0\n");
  Result<Trajectory> dup = readEurocCsv(csv);
  ASSERT_FALSE(dup.isOk());
  EXPECT_NE(dup.status().message().find(csv + ":3"), std::string::npos) << dup.status().message();
}

TEST_F(IoTrajectory, MalformedLinesNameFileLineAndField) {
  const std::string path = write("bad.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 zero 0 0 0 1\n");
  Result<Trajectory> traj = readTum(path);
  ASSERT_FALSE(traj.isOk());
  EXPECT_EQ(traj.status().code(), Errc::kCorrupt);
  EXPECT_NE(traj.status().message().find(path + ":2"), std::string::npos) << traj.status().message();
  EXPECT_NE(traj.status().message().find("'zero'"), std::string::npos) << traj.status().message();

  const std::string short_line = write("short.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n");
  Result<Trajectory> s = readTum(short_line);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.status().message().find(short_line + ":2"), std::string::npos) << s.status().message();

  const std::string bad_q = write("q.txt", "1.0 0 0 0 0 0 0 3\n");
  Result<Trajectory> q = readTum(bad_q);
  ASSERT_FALSE(q.isOk());
  EXPECT_NE(q.status().message().find(bad_q + ":1"), std::string::npos) << q.status().message();

  const std::string odd = write("odd.txt", "1 2 3\n");
  Result<Trajectory> o = readTrajectoryAuto(odd);
  ASSERT_FALSE(o.isOk());
  EXPECT_EQ(o.status().code(), Errc::kUnsupported);
  EXPECT_NE(o.status().message().find(odd + ":1"), std::string::npos) << o.status().message();
}

TEST_F(IoTrajectory, KittiWithoutTimesSaysWhatIsMissing) {
  const std::string path = write("alone/poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n");
  Result<Trajectory> traj = readKittiPoses(path);
  ASSERT_FALSE(traj.isOk());
  EXPECT_EQ(traj.status().code(), Errc::kNotFound);
  EXPECT_NE(traj.status().message().find("times.txt"), std::string::npos) << traj.status().message();

  const std::string times = write("alone/times.txt", "0.0\n");
  const std::string two = write("alone/two.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 0\n");
  Result<Trajectory> short_times = readKittiPoses(two);
  ASSERT_FALSE(short_times.isOk());
  EXPECT_NE(short_times.status().message().find(times), std::string::npos) << short_times.status().message();
}

TEST(IoNearestPose, FindsNearestWithinTolerance) {
  Trajectory traj;
  for (std::int64_t t : {100, 200, 300}) traj.push_back({t, SE3()});
  EXPECT_EQ(nearestPoseIndex(traj, 100, 0), 0);
  EXPECT_EQ(nearestPoseIndex(traj, 240, 50), 1);
  EXPECT_EQ(nearestPoseIndex(traj, 260, 50), 2);
  EXPECT_EQ(nearestPoseIndex(traj, 250, 10), -1);
  EXPECT_EQ(nearestPoseIndex(traj, 50, 49), -1);
  EXPECT_EQ(nearestPoseIndex(traj, 50, 50), 0);
  EXPECT_EQ(nearestPoseIndex(traj, 1000, 1000), 2);
  EXPECT_EQ(nearestPoseIndex(Trajectory(), 0, 1000), -1);
}

}  // namespace
}  // namespace flyvo::io
