// Two-view initialiser: model selection and motion/structure recovery on synthetic point sets,
// the whole KLT pipeline on rendered images, refusal on degenerate starts, and real data:
// the static EuRoC start must never initialise, UZH's planar checkerboard and KITTI's street
// must initialise with the reference motion direction.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "data.h"
#include "dataset_cameras.h"
#include "euroc_camera.h"
#include "flyvo/initializer/initializer.h"
#include "terrain_scene.h"

namespace flyvo::initializer {
namespace {

namespace fs = std::filesystem;
using testsupport::pinholeCamera;
using testsupport::TerrainScene;

// A camera looking straight down from height h above (x, y).
SE3 downwardPose(double x, double y, double h) { return testsupport::downwardPose({x, y, h}); }
using testsupport::dataDir;

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}
double rotationErrorDeg(const SE3& a, const SE3& b) {
  return logSO3(a.unitQuaternion().conjugate() * b.unitQuaternion()).norm() * 180.0 / M_PI;
}

// ------------------------------------------------------------ synthetic point sets

struct PointSet {
  std::vector<Correspondence> matches;
  std::vector<Eigen::Vector3d> p_ref;  // true points, reference frame
};

// Projects world points into two cameras with Gaussian pixel noise.
PointSet makeMatches(const CameraModel& cam, const SE3& T_w_ref, const SE3& T_w_cur,
                     const std::vector<Eigen::Vector3d>& p_w, double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_px);
  PointSet s;
  for (const Eigen::Vector3d& p : p_w) {
    const Eigen::Vector3d pr = T_w_ref.inverse() * p, pc = T_w_cur.inverse() * p;
    Correspondence m;
    if (!cam.project(pr, &m.px_ref) || !cam.project(pc, &m.px_cur)) continue;
    if (!cam.isInFrame(m.px_ref, 2) || !cam.isInFrame(m.px_cur, 2)) continue;
    m.px_ref += Eigen::Vector2d(n(rng), n(rng));
    m.px_cur += Eigen::Vector2d(n(rng), n(rng));
    if (!cam.unproject(m.px_ref, &m.f_ref) || !cam.unproject(m.px_cur, &m.f_cur)) continue;
    s.matches.push_back(m);
    s.p_ref.push_back(pr);
  }
  return s;
}

std::vector<Eigen::Vector3d> groundPoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < n; ++i) p.emplace_back(u(rng), u(rng), 0.0);
  return p;
}

// Points spread through a volume: heights 0..2.2 m under a camera at 3 m.
std::vector<Eigen::Vector3d> volumePoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.3, 1.3), h(0.0, 2.2);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < n; ++i) p.emplace_back(u(rng), u(rng), h(rng));
  return p;
}

// Checks motion direction, rotation and structure (up to the result's scale) against truth.
void expectMatchesTruth(const TwoViewResult& r, const PointSet& s, const SE3& T_cur_ref_true, double max_dir_deg,
                        double max_struct_rel) {
  EXPECT_LT(angleDeg(r.T_cur_ref.translation(), T_cur_ref_true.translation()), max_dir_deg);
  EXPECT_LT(rotationErrorDeg(r.T_cur_ref, T_cur_ref_true), 0.5);
  // Structure: the result is in its own scale; compare after one least-squares scale.
  ASSERT_GT(r.points.size(), 20u);
  std::vector<Eigen::Vector3d> truth;
  for (const InitPoint& p : r.points) {
    // Find the true point of this match by its reference pixel.
    double best = 1e9;
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < s.matches.size(); ++i) {
      const double d = (s.matches[i].px_ref - p.px_ref).squaredNorm();
      if (d < best) {
        best = d;
        t = s.p_ref[i];
      }
    }
    truth.push_back(t);
  }
  double num = 0, den = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    num += truth[i].dot(r.points[i].p_ref);
    den += r.points[i].p_ref.squaredNorm();
  }
  const double k = num / den;
  std::vector<double> rel;
  for (std::size_t i = 0; i < truth.size(); ++i)
    rel.push_back((k * r.points[i].p_ref - truth[i]).norm() / truth[i].norm());
  std::sort(rel.begin(), rel.end());
  EXPECT_LT(rel[rel.size() / 2], max_struct_rel);
}

TEST(InitializerTwoView, PicksHomographyOnPlanarGround) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w_ref = downwardPose(0, 0, 3.0);
  const SE3 T_w_cur =
      downwardPose(0.45, 0.15, 2.95) * SE3(expSO3(Eigen::Vector3d(0.03, -0.02, 0.06)), Eigen::Vector3d::Zero());
  const PointSet s = makeMatches(cam, T_w_ref, T_w_cur, groundPoints(600, 1), 0.5, 2);
  ASSERT_GT(s.matches.size(), 150u);
  InitializerConfig cfg;
  auto r = Initializer::solveTwoView(s.matches, cfg, cam.fx);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_EQ(r->model, TwoViewModel::kHomography);
  EXPECT_GT(r->score_ratio_h, cfg.homography_ratio);
  const SE3 T_cur_ref = T_w_cur.inverse() * T_w_ref;
  expectMatchesTruth(*r, s, T_cur_ref, 3.0, 0.02);
  // Scale: the median depth of the points is the configured 1.
  std::vector<double> z;
  for (const InitPoint& p : r->points) z.push_back(p.p_ref.z());
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
  EXPECT_NEAR(z[z.size() / 2], 1.0, 1e-9);
  // The chosen plane normal is the ground's, seen from the reference camera (along its z).
  EXPECT_GT(std::abs(r->plane_normal_ref.normalized().z()), 0.99);
}

TEST(InitializerTwoView, PicksEssentialOnGeneralScene) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w_ref = downwardPose(0, 0, 3.0);
  const SE3 T_w_cur =
      downwardPose(0.4, -0.2, 2.9) * SE3(expSO3(Eigen::Vector3d(-0.02, 0.04, 0.03)), Eigen::Vector3d::Zero());
  const PointSet s = makeMatches(cam, T_w_ref, T_w_cur, volumePoints(600, 3), 0.5, 4);
  ASSERT_GT(s.matches.size(), 150u);
  InitializerConfig cfg;
  auto r = Initializer::solveTwoView(s.matches, cfg, cam.fx);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_EQ(r->model, TwoViewModel::kEssential);
  EXPECT_LT(r->score_ratio_h, cfg.homography_ratio);
  expectMatchesTruth(*r, s, T_w_cur.inverse() * T_w_ref, 3.0, 0.03);
}

// A few points near infinity (sky, the far end of a street) triangulate at huge, noisy
// depths. They must not set the map scale: adding 6 % of them to a general scene keeps the
// scale (baseline in map units) within 15 %. A mean-depth scale shrank it 16x here.
TEST(InitializerTwoView, FarPointsDoNotSetTheScale) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w_ref = downwardPose(0, 0, 3.0);
  const SE3 T_w_cur =
      downwardPose(0.4, -0.2, 2.9) * SE3(expSO3(Eigen::Vector3d(-0.02, 0.04, 0.03)), Eigen::Vector3d::Zero());
  const std::vector<Eigen::Vector3d> near = volumePoints(600, 3);
  std::vector<Eigen::Vector3d> with_far = near;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  // 300 m below the camera, inside its view cone.
  for (int i = 0; i < 36; ++i) with_far.emplace_back(u(rng) * 300.0, u(rng) * 300.0, 3.0 - 300.0);
  InitializerConfig cfg;
  const PointSet s_near = makeMatches(cam, T_w_ref, T_w_cur, near, 0.5, 4);
  const PointSet s_far = makeMatches(cam, T_w_ref, T_w_cur, with_far, 0.5, 4);
  ASSERT_GT(s_far.matches.size(), s_near.matches.size() + 20);
  auto r_near = Initializer::solveTwoView(s_near.matches, cfg, cam.fx);
  auto r_far = Initializer::solveTwoView(s_far.matches, cfg, cam.fx);
  ASSERT_TRUE(r_near.isOk()) << r_near.status().toString();
  ASSERT_TRUE(r_far.isOk()) << r_far.status().toString();
  const double ratio = r_far->T_cur_ref.translation().norm() / r_near->T_cur_ref.translation().norm();
  EXPECT_NEAR(ratio, 1.0, 0.15);
}

// A tilted ground seen by a forward-tilted camera: still a homography, still the true motion.
TEST(InitializerTwoView, HomographyOnObliqueGroundWithDistortion) {
  CameraModel cam = pinholeCamera(752, 480, 458.0);
  cam.distortion = DistortionModel::kRadTan;
  cam.d = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
  const SE3 tilt(expSO3(Eigen::Vector3d(0.35, 0.0, 0.0)), Eigen::Vector3d::Zero());
  const SE3 T_w_ref = downwardPose(0, 0, 2.5) * tilt;
  const SE3 T_w_cur =
      downwardPose(0.3, 0.25, 2.5) * tilt * SE3(expSO3(Eigen::Vector3d(0.0, 0.03, 0.0)), Eigen::Vector3d::Zero());
  const PointSet s = makeMatches(cam, T_w_ref, T_w_cur, groundPoints(400, 5), 0.5, 6);
  ASSERT_GT(s.matches.size(), 150u);
  auto r = Initializer::solveTwoView(s.matches, InitializerConfig{}, cam.fx);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_EQ(r->model, TwoViewModel::kHomography);
  expectMatchesTruth(*r, s, T_w_cur.inverse() * T_w_ref, 3.0, 0.02);
}

// A forward camera over a flat road: the two homography motions both put every point in
// front of both cameras, and the false one's plane faces the camera. Without the facing-plane
// prior the solver must refuse (or, if cheirality decides, be right) -- never return the
// false motion.
TEST(InitializerTwoView, ForwardOverRoadNeverReturnsTheFalseMotion) {
  const CameraModel cam = pinholeCamera(1226, 370, 707.0);
  // Camera 1.65 m above the road, looking along world +x (camera z), y down.
  Eigen::Matrix3d R_w_c;
  R_w_c << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const SE3 T_w_ref(R_w_c, Eigen::Vector3d(0, 0, 1.65));
  const SE3 T_w_cur(R_w_c * expSO3(Eigen::Vector3d(0, 0.01, 0)).toRotationMatrix(), Eigen::Vector3d(0.8, 0.05, 1.65));
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(3.0, 30.0), uy(-8.0, 8.0);
  std::vector<Eigen::Vector3d> road;
  for (int i = 0; i < 800; ++i) road.emplace_back(ux(rng), uy(rng), 0.0);
  const PointSet s = makeMatches(cam, T_w_ref, T_w_cur, road, 0.5, 12);
  ASSERT_GT(s.matches.size(), 150u);
  InitializerConfig cfg;
  cfg.prefer_facing_plane = false;
  TwoViewDiagnostics diag;
  auto r = Initializer::solveTwoView(s.matches, cfg, cam.fx, &diag);
  const SE3 T_cur_ref = T_w_cur.inverse() * T_w_ref;
  std::printf("forward over road: %s (%s), good %d vs %d\n", r.isOk() ? "initialised" : "refused",
              initReasonName(diag.reason), diag.good_points, diag.second_good_points);
  if (r.isOk()) {
    EXPECT_LT(angleDeg(r->T_cur_ref.translation(), T_cur_ref.translation()), 5.0);
  } else {
    EXPECT_NE(diag.reason, InitReason::kNone);
  }
  // With the prior on, the facing-plane pick is the false motion here (documented limit).
  cfg.prefer_facing_plane = true;
  auto r2 = Initializer::solveTwoView(s.matches, cfg, cam.fx, &diag);
  if (r2.isOk()) {
    std::printf("  with prefer_facing_plane: direction error %.1f deg\n",
                angleDeg(r2->T_cur_ref.translation(), T_cur_ref.translation()));
  }
}

// The height prior makes the map metric: the recovered baseline is the true one.
TEST(InitializerTwoView, HeightPriorGivesMetricScale) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w_ref = downwardPose(0, 0, 3.0);
  const SE3 T_w_cur = downwardPose(0.45, 0.15, 3.0);
  const PointSet s = makeMatches(cam, T_w_ref, T_w_cur, groundPoints(300, 7), 0.5, 8);
  InitializerConfig cfg;
  cfg.height_above_ground_m = 3.0;
  auto r = Initializer::solveTwoView(s.matches, cfg, cam.fx);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  const double t_true = (T_w_cur.inverse() * T_w_ref).translation().norm();
  EXPECT_NEAR(r->T_cur_ref.translation().norm(), t_true, 0.03 * t_true);
}

TEST(InitializerTwoView, RefusesPureRotation) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w_ref = downwardPose(0, 0, 3.0);
  const SE3 T_w_cur = T_w_ref * SE3(expSO3(Eigen::Vector3d(0.05, -0.08, 0.1)), Eigen::Vector3d::Zero());
  for (bool planar : {true, false}) {
    const PointSet s =
        makeMatches(cam, T_w_ref, T_w_cur, planar ? groundPoints(600, 9) : volumePoints(600, 9), 0.5, 10);
    ASSERT_GT(s.matches.size(), 100u);
    TwoViewDiagnostics diag;
    auto r = Initializer::solveTwoView(s.matches, InitializerConfig{}, cam.fx, &diag);
    EXPECT_FALSE(r.isOk()) << "planar=" << planar << " initialised on a pure rotation";
    EXPECT_NE(diag.reason, InitReason::kNone);
  }
}

TEST(InitializerTwoView, RefusesStandingStill) {
  const CameraModel cam = pinholeCamera();
  const SE3 T_w = downwardPose(0, 0, 3.0);
  for (unsigned seed = 0; seed < 5; ++seed) {
    const PointSet s = makeMatches(cam, T_w, T_w, volumePoints(300, seed), 0.7, 100 + seed);
    auto r = Initializer::solveTwoView(s.matches, InitializerConfig{}, cam.fx);
    EXPECT_FALSE(r.isOk()) << "seed " << seed;
  }
}

TEST(InitializerConfigTest, RejectsBadValuesByName) {
  InitializerConfig cfg;
  cfg.klt_window_px = 20;
  auto r = Initializer::create(cfg, pinholeCamera());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("klt_window_px"), std::string::npos);
  cfg = InitializerConfig{};
  cfg.homography_ratio = 1.5;
  r = Initializer::create(cfg, pinholeCamera());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("homography_ratio"), std::string::npos);
}

// ------------------------------------------------------------ rendered image sequences

struct RenderedRun {
  bool initialised = false;
  int frames_used = 0;
  TwoViewResult result;
  SE3 T_w_ref, T_w_cur;
};

RenderedRun runRendered(TerrainScene& scene, const CameraModel& cam, const std::vector<SE3>& poses) {
  RenderedRun run;
  auto init = Initializer::create(InitializerConfig{}, cam);
  EXPECT_TRUE(init.isOk());
  if (!init.isOk()) return run;
  Image8 img;
  int ref_index = 0;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    scene.render(cam, poses[k], &img);
    const InitState before = init->state();
    const InitStep step = init->addFrame(img.view().asConst(), static_cast<std::int64_t>(k) * 14'285'714);
    if (before != InitState::kTracking && step.state == InitState::kTracking) ref_index = static_cast<int>(k);
    if (step.state == InitState::kInitialised) {
      run.initialised = true;
      run.frames_used = static_cast<int>(k) + 1;
      run.result = init->result();
      run.T_w_ref = poses[static_cast<std::size_t>(ref_index)];
      run.T_w_cur = poses[k];
      break;
    }
  }
  return run;
}

TEST(InitializerImages, InitialisesWithHomographyOverRenderedGround) {
  const CameraModel cam = pinholeCamera();
  TerrainScene& scene = TerrainScene::flat();
  std::vector<SE3> poses;
  for (int k = 0; k < 20; ++k)
    poses.push_back(downwardPose(0.04 * k, 0.015 * k, 3.0) *
                    SE3(expSO3(Eigen::Vector3d(0, 0, 0.004 * k)), Eigen::Vector3d::Zero()));
  const RenderedRun run = runRendered(scene, cam, poses);
  ASSERT_TRUE(run.initialised);
  EXPECT_EQ(run.result.model, TwoViewModel::kHomography);
  const SE3 T_cur_ref = run.T_w_cur.inverse() * run.T_w_ref;
  EXPECT_LT(angleDeg(run.result.T_cur_ref.translation(), T_cur_ref.translation()), 3.0);
  EXPECT_LT(rotationErrorDeg(run.result.T_cur_ref, T_cur_ref), 0.5);
  EXPECT_GE(static_cast<int>(run.result.points.size()), InitializerConfig{}.min_inliers);
  // Every triangulated point lies on the ground, up to the map scale.
  const double scale = T_cur_ref.translation().norm() / run.result.T_cur_ref.translation().norm();
  int on_ground = 0;
  for (const InitPoint& p : run.result.points) {
    const Eigen::Vector3d p_w = run.T_w_ref * (p.p_ref * scale);
    if (std::abs(p_w.z()) < 0.05) ++on_ground;
  }
  EXPECT_GE(on_ground, 0.95 * static_cast<double>(run.result.points.size()));
}

TEST(InitializerImages, InitialisesWithEssentialOverRenderedRelief) {
  const CameraModel cam = pinholeCamera();
  // Relief, craters and rocks: much of the image is well off any one plane.
  TerrainScene& scene = TerrainScene::relief();
  std::vector<SE3> poses;
  for (int k = 0; k < 20; ++k) poses.push_back(downwardPose(0.04 * k, -0.02 * k, 3.5));
  const RenderedRun run = runRendered(scene, cam, poses);
  ASSERT_TRUE(run.initialised);
  EXPECT_EQ(run.result.model, TwoViewModel::kEssential);
  const SE3 T_cur_ref = run.T_w_cur.inverse() * run.T_w_ref;
  EXPECT_LT(angleDeg(run.result.T_cur_ref.translation(), T_cur_ref.translation()), 5.0);
  EXPECT_LT(rotationErrorDeg(run.result.T_cur_ref, T_cur_ref), 0.5);
}

// The same rendered ground, with the camera holding still (a hover): never initialise.
TEST(InitializerImages, HoveringCameraStaysInitialising) {
  const CameraModel cam = pinholeCamera(320, 240, 210.0);
  TerrainScene& scene = TerrainScene::flat();
  Image8 img;
  InitializerConfig cfg;
  cfg.min_median_disparity_px = 0.5;  // let the geometric checks, not the disparity gate, decide
  auto init = Initializer::create(cfg, cam);
  ASSERT_TRUE(init.isOk());
  int geometric_refusals = 0;
  for (int k = 0; k < 30; ++k) {
    // The jitter of a hovering vehicle: up to 1.4 cm at 3 m, about one pixel here.
    const SE3 T = downwardPose(0.01 * std::sin(0.7 * k), 0.01 * std::cos(1.3 * k), 3.0);
    scene.render(cam, T, &img);
    const InitStep step = init->addFrame(img.view().asConst(), k);
    ASSERT_NE(step.state, InitState::kInitialised) << "frame " << k;
    if (step.reason != InitReason::kSmallDisparity && step.reason != InitReason::kNone) ++geometric_refusals;
  }
  EXPECT_GT(geometric_refusals, 0);  // the geometry was really tried
}

// ------------------------------------------------------------ real data

std::vector<std::string> readEurocImages(const fs::path& cam_dir) {
  std::vector<std::string> files;
  std::ifstream in(cam_dir / "data.csv");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto comma = line.find(',');
    if (comma == std::string::npos) continue;
    std::string name = line.substr(comma + 1);
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    files.push_back((cam_dir / "data" / name).string());
  }
  return files;
}

// The MAV stands still on the ground for all 95 frames: the initialiser must never pass, with
// the default configuration nor with the disparity gate opened so the geometry has to refuse.
TEST(InitializerRealData, EurocStaticStartNeverInitialises) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const fs::path dir = dataDir() / "euroc_v1_01_easy_micro";
  const CameraModel cam = testsupport::eurocCam0();
  const std::vector<std::string> files = readEurocImages(dir / "mav0" / "cam0");
  ASSERT_EQ(files.size(), 95u);
  for (double gate : {InitializerConfig{}.min_median_disparity_px, 1.0}) {
    InitializerConfig cfg;
    cfg.min_median_disparity_px = gate;
    auto init = Initializer::create(cfg, cam);
    ASSERT_TRUE(init.isOk());
    int tracking = 0, tried_geometry = 0;
    for (std::size_t k = 0; k < files.size(); ++k) {
      const cv::Mat img = cv::imread(files[k], cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(img.empty()) << files[k];
      const ImageView8 view{img.data, img.cols, img.rows, static_cast<std::ptrdiff_t>(img.step)};
      const InitStep step = init->addFrame(view, static_cast<std::int64_t>(k));
      ASSERT_NE(step.state, InitState::kInitialised)
          << "false initialisation at frame " << k << " (gate " << gate << " px), parallax "
          << init->result().median_parallax_deg << " deg";
      if (step.state == InitState::kTracking) ++tracking;
      if (step.reason != InitReason::kSmallDisparity && step.reason != InitReason::kNone) ++tried_geometry;
    }
    EXPECT_GT(tracking, 90) << "the corners must be tracked, not lost";
    if (gate < 2.0) {
      EXPECT_GT(tried_geometry, 0) << "with the gate open the geometry must be tried";
    }
  }
}

// A handheld camera over a checkerboard on a table: a plane. Raw distorted images.
TEST(InitializerRealData, UzhCheckerboardInitialisesWithHomography) {
  FLYVO_REQUIRE_DATA("uzh_vamr_ex1_checkerboard_first400");
  const fs::path dir = dataDir() / "uzh_vamr_ex1_checkerboard_first400";
  const CameraModel cam = testsupport::uzhVamrCam();  // SOURCE.md's normalised form of D.txt
  std::vector<SE3> T_c_w;                             // poses.txt: cam_T_w as axis-angle + translation
  {
    std::ifstream in(dir / "poses.txt");
    double wx, wy, wz, tx, ty, tz;
    while (in >> wx >> wy >> wz >> tx >> ty >> tz)
      T_c_w.emplace_back(expSO3(Eigen::Vector3d(wx, wy, wz)), Eigen::Vector3d(tx, ty, tz));
  }
  ASSERT_GE(T_c_w.size(), 400u);
  auto init = Initializer::create(InitializerConfig{}, cam);
  ASSERT_TRUE(init.isOk());
  int ref = -1, cur = -1;
  for (int k = 0; k < 60; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "img_%04d.jpg", k + 1);
    const cv::Mat img = cv::imread((dir / "images" / name).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(img.empty()) << name;
    const InitState before = init->state();
    const InitStep step = init->addFrame({img.data, img.cols, img.rows, static_cast<std::ptrdiff_t>(img.step)}, k);
    if (std::getenv("FLYVO_TEST_VERBOSE") != nullptr) {
      std::printf("frame %d: %s, %s, %d tracks, disparity %.1f px, %s R_H %.2f inl %d good %d/%d off %d/%d par %.2f\n",
                  k, initStateName(step.state), initReasonName(step.reason), step.n_tracks, step.median_disparity_px,
                  twoViewModelName(step.two_view.model), step.two_view.score_ratio_h, step.two_view.model_inliers,
                  step.two_view.good_points, step.two_view.second_good_points, step.two_view.off_plane_support,
                  step.two_view.off_plane_support_second, step.two_view.median_parallax_deg);
    }
    if (before != InitState::kTracking && step.state == InitState::kTracking) ref = k;
    if (step.state == InitState::kInitialised) {
      cur = k;
      break;
    }
  }
  ASSERT_GE(cur, 0) << "did not initialise within 60 frames";
  EXPECT_LT(cur, 30) << "initialised at frame " << cur;
  const TwoViewResult& r = init->result();
  EXPECT_EQ(r.model, TwoViewModel::kHomography);
  const SE3 T_cur_ref = T_c_w[static_cast<std::size_t>(cur)] * T_c_w[static_cast<std::size_t>(ref)].inverse();
  EXPECT_LT(angleDeg(r.T_cur_ref.translation(), T_cur_ref.translation()), 10.0);
  EXPECT_LT(rotationErrorDeg(r.T_cur_ref, T_cur_ref), 1.0);
  std::printf("UZH: reference %d, initialised at %d, %zu points, R_H %.2f, parallax %.2f deg, dir err %.2f deg\n", ref,
              cur, r.points.size(), r.score_ratio_h, r.median_parallax_deg,
              angleDeg(r.T_cur_ref.translation(), T_cur_ref.translation()));
}

// A car on a street (rectified, pinhole): general 3-D structure, forward motion.
TEST(InitializerRealData, KittiStreetInitialisesWithin30Frames) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const fs::path dir = dataDir() / "kitti_odometry_07_first160";
  const CameraModel cam = testsupport::kittiP0Cam();
  std::vector<SE3> T_w_c;
  {
    std::ifstream in(dir / "poses" / "07.txt");
    std::string line;
    while (std::getline(in, line)) {
      std::istringstream ss(line);
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) ss >> T(r, c);
      }
      T_w_c.emplace_back(T);
    }
  }
  ASSERT_GE(T_w_c.size(), 160u);
  auto init = Initializer::create(InitializerConfig{}, cam);
  ASSERT_TRUE(init.isOk());
  int ref = -1, cur = -1;
  for (int k = 0; k < 60; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", k);
    const cv::Mat img = cv::imread((dir / "image_0" / name).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(img.empty()) << name;
    const InitState before = init->state();
    const InitStep step = init->addFrame({img.data, img.cols, img.rows, static_cast<std::ptrdiff_t>(img.step)}, k);
    if (std::getenv("FLYVO_TEST_VERBOSE") != nullptr) {
      std::printf("frame %d: %s, %s, %d tracks, disparity %.1f px, %s R_H %.2f inl %d good %d/%d off %d/%d par %.2f\n",
                  k, initStateName(step.state), initReasonName(step.reason), step.n_tracks, step.median_disparity_px,
                  twoViewModelName(step.two_view.model), step.two_view.score_ratio_h, step.two_view.model_inliers,
                  step.two_view.good_points, step.two_view.second_good_points, step.two_view.off_plane_support,
                  step.two_view.off_plane_support_second, step.two_view.median_parallax_deg);
    }
    if (before != InitState::kTracking && step.state == InitState::kTracking) ref = k;
    if (step.state == InitState::kInitialised) {
      cur = k;
      break;
    }
  }
  ASSERT_GE(cur, 0) << "did not initialise within 60 frames";
  EXPECT_LT(cur, 30) << "initialised at frame " << cur;
  const TwoViewResult& r = init->result();
  const SE3 T_cur_ref = T_w_c[static_cast<std::size_t>(cur)].inverse() * T_w_c[static_cast<std::size_t>(ref)];
  EXPECT_EQ(r.model, TwoViewModel::kEssential);
  EXPECT_LT(angleDeg(r.T_cur_ref.translation(), T_cur_ref.translation()), 5.0);
  EXPECT_LT(rotationErrorDeg(r.T_cur_ref, T_cur_ref), 1.0);
  std::printf("KITTI: reference %d, initialised at %d, %zu points, R_H %.2f, parallax %.2f deg, dir err %.2f deg\n",
              ref, cur, r.points.size(), r.score_ratio_h, r.median_parallax_deg,
              angleDeg(r.T_cur_ref.translation(), T_cur_ref.translation()));
}

}  // namespace
}  // namespace flyvo::initializer
