// The planar motion model on the synthetic rover (flyvo-synth --scenario rover), at half
// resolution and 35 Hz so the segments that stress a ground robot render in seconds: the
// stop-and-go leg (three drives with standstills between) and the turn on the spot of more
// than a full turn.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/frontend/planar.h"
#include "flyvo/odometry/odometry.h"
#include "flyvo/synth/synth.h"
#include "frame_cache.h"

namespace flyvo::frontend {
namespace {

constexpr double kRateHz = 35.0;

struct Segment {
  const char* name;
  double t0_s;
  double t1_s;
};
// Lap times of the rover scenario (hal/synth/rover.cpp).
constexpr Segment kStopAndGo = {"stop-and-go", 20.0, 27.5};           // drive, stop, drive, stop
constexpr Segment kTurnOnTheSpot = {"turn on the spot", 30.5, 43.5};  // 450 degrees

int frameCount(const Segment& s) { return static_cast<int>((s.t1_s - s.t0_s) * kRateHz); }
double timeOf(const Segment& s, int k) { return s.t0_s + k / kRateHz; }

CameraModel halfCamera() { return synth::defaultCamera().scaled(0.5); }

// Renders both segments once for all cases (through the frame cache under emulation).
class PlanarRover : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cam_ = new CameraModel(halfCamera());
    frames_ = new std::vector<Image8>();
    for (const Segment* s : {&kStopAndGo, &kTurnOnTheSpot}) {
      for (int k = 0; k < frameCount(*s); ++k) frames_->emplace_back(cam_->width, cam_->height);
    }
    const auto render = [] {
      synth::TerrainConfig base;
      base.seed = 1;
      auto terrain = synth::Terrain::generate(synth::roverTerrain(base, false));
      ASSERT_TRUE(terrain.isOk()) << terrain.status().toString();
      auto renderer = synth::Renderer::create(**terrain, *cam_);
      ASSERT_TRUE(renderer.isOk()) << renderer.status().toString();
      const synth::Scenario rover(synth::ScenarioKind::kRover);
      std::size_t i = 0;
      for (const Segment* s : {&kStopAndGo, &kTurnOnTheSpot}) {
        for (int k = 0; k < frameCount(*s); ++k) {
          ASSERT_TRUE((*renderer)->render(rover.T_w_c(timeOf(*s, k)), {}, (*frames_)[i++].view()).isOk());
        }
      }
    };
#ifdef FLYVO_UNDER_EMULATION
    if (testsupport::readOrRenderFrames(FLYVO_TEST_WORK_DIR "/planar_rover_frames", frames_, render)) return;
#endif
    render();
  }
  static void TearDownTestSuite() {
    delete frames_;
    delete cam_;
  }

  static odometry::OdometryConfig config() {
    odometry::OdometryConfig c;
    TrackerConfig& t = c.tracker;
    t.motion_model = MotionModel::kPlanar;
    t.planar.T_body_cam = synth::roverT_flu_cam();
    t.use_depth_filter = false;
    t.pyramid_levels = 4;
    t.align.max_level = 3;
    t.reproject.max_features = 120;
    t.detector.max_corners = 200;
    t.detector.cell_px = 20;
    t.reproject.cell_px = 20;
    return c;
  }

  // First frame index of a segment in frames_.
  static std::size_t firstFrame(const Segment& s) {
    return &s == &kStopAndGo ? 0 : static_cast<std::size_t>(frameCount(kStopAndGo));
  }

  struct Run {
    bool initialised_on_first = false;
    int tracked = 0;
    int frames = 0;
    long allocations_after_warmup = 0;
    // Camera position on the ground relative to the first frame, against the truth, each in
    // its own world turned to the first camera's heading.
    double final_error_m = 0.0;
    double path_m = 0.0;
  };

  static Run run(const Segment& s) {
    Run r;
    odometry::Odometry vo;
    EXPECT_TRUE(vo.configure(config(), *cam_).isOk());
    const synth::Scenario rover(synth::ScenarioKind::kRover);
    const SE3 T_w_c0_true = rover.T_w_c(s.t0_s);
    SE3 T_w_c0_est;
    Eigen::Vector2d last_true = Eigen::Vector2d::Zero();
    for (int k = 0; k < frameCount(s); ++k) {
      const ImageView8 img = std::as_const((*frames_)[firstFrame(s) + static_cast<std::size_t>(k)]).view();
      const auto before = testsupport::processAllocs().allocations;
      const odometry::OdometryResult o =
          vo.processFrame(img, static_cast<std::int64_t>(std::llround(timeOf(s, k) * 1e9)));
      if (k >= 5) r.allocations_after_warmup += static_cast<long>(testsupport::processAllocs().allocations - before);
      if (k == 0) {
        r.initialised_on_first = o.initialised_now && o.frame.pose_valid;
        T_w_c0_est = o.frame.T_w_c;
      }
      ++r.frames;
      if (!o.frame.pose_valid) continue;
      ++r.tracked;
      const Eigen::Vector2d p_true = groundOffset(T_w_c0_true, rover.T_w_c(timeOf(s, k)));
      const Eigen::Vector2d p_est = groundOffset(T_w_c0_est, o.frame.T_w_c);
      r.path_m += (p_true - last_true).norm();
      last_true = p_true;
      r.final_error_m = (p_true - p_est).norm();
    }
    return r;
  }

  // Where T_w_c stands on the ground relative to T_w_c0, in axes turned to T_w_c0's heading.
  static Eigen::Vector2d groundOffset(const SE3& T_w_c0, const SE3& T_w_c) {
    const Eigen::Vector3d x0 = T_w_c0.rotationMatrix().col(0);
    const double yaw0 = std::atan2(x0.y(), x0.x());
    const Eigen::Vector3d d = T_w_c.translation() - T_w_c0.translation();
    return Eigen::Rotation2Dd(-yaw0) * Eigen::Vector2d(d.x(), d.y());
  }

  static CameraModel* cam_;
  static std::vector<Image8>* frames_;
};
CameraModel* PlanarRover::cam_ = nullptr;
std::vector<Image8>* PlanarRover::frames_ = nullptr;

// One case for both segments: the render is most of its time.
TEST_F(PlanarRover, StopAndGoAndTurnOnTheSpotKeepTrackFromTheFirstFrame) {
  for (const Segment* s : {&kStopAndGo, &kTurnOnTheSpot}) {
    SCOPED_TRACE(s->name);
    const Run r = run(*s);
    std::printf("%s: %d of %d frames tracked, %.4f m off after %.3f m\n", s->name, r.tracked, r.frames, r.final_error_m,
                r.path_m);
    EXPECT_TRUE(r.initialised_on_first);
    EXPECT_EQ(r.tracked, r.frames);
    EXPECT_LT(r.final_error_m, 0.01 * r.path_m + 0.005) << "path " << r.path_m << " m";
    EXPECT_EQ(r.allocations_after_warmup, 0) << "the planar per-frame path allocated";
  }
}

TEST(PlanarGround, DepthOfTheGroundFromTheMount) {
  const CameraModel cam = halfCamera();
  PlanarConfig c;
  c.T_body_cam = synth::roverT_flu_cam();
  PlanarGround g;
  ASSERT_TRUE(g.configure(c, true, cam).isOk());
  // Straight down from 0.5 m: the principal point is 0.5 m deep.
  double d = 0.0;
  ASSERT_TRUE(g.depthAt(0, Eigen::Vector2f(static_cast<float>(cam.cx), static_cast<float>(cam.cy)), &d));
  EXPECT_NEAR(d, synth::kRoverCameraHeightM, 1e-9);
  EXPECT_NEAR(g.T_w_c0().translation().z(), synth::kRoverCameraHeightM, 1e-12);
  // The same pose overlaps itself fully; a metre away, not at all.
  EXPECT_DOUBLE_EQ(g.groundOverlap(g.T_w_c0(), g.T_w_c0().inverse()), 1.0);
  SE3 far = g.T_w_c0();
  far.translation().x() += 1.0;
  EXPECT_DOUBLE_EQ(g.groundOverlap(g.T_w_c0(), far.inverse()), 0.0);
}

// Ground points seen from 2 cm above the configured height: free, the pose follows them;
// with a heavy prior, it keeps the height and the mount's tilt.
TEST(PlanarGround, PriorHoldsHeightAndTilt) {
  const CameraModel cam = halfCamera();
  PlanarConfig c;
  c.T_body_cam = synth::roverT_flu_cam();
  PlanarGround g;
  ASSERT_TRUE(g.configure(c, true, cam).isOk());
  SE3 T_w_c_true = g.T_w_c0();
  T_w_c_true.translation().z() += 0.02;
  std::vector<PoseObservation> obs;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d p_w(0.25 + 0.04 * (i % 8) - 0.14, 0.05 * (i / 8) - 0.1, 0.0);
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(T_w_c_true.inverse() * p_w, &uv));
    obs.push_back(PoseObservation{p_w, uv, 0});
  }
  std::vector<std::uint8_t> inlier(obs.size());
  for (const double weight : {0.0, 1e6}) {
    c.prior_weight = weight;
    ASSERT_TRUE(g.configure(c, true, cam).isOk());
    SE3 T_c_w = g.T_w_c0().inverse();
    optimizePose(cam, obs, inlier, PoseRefineConfig{}, &T_c_w, weight > 0.0 ? &g : nullptr);
    const double z = T_c_w.inverse().translation().z();
    EXPECT_NEAR(z, weight > 0.0 ? synth::kRoverCameraHeightM : synth::kRoverCameraHeightM + 0.02, 1e-3) << weight;
  }
}

TEST(PlanarGround, RefusesACameraThatDoesNotSeeTheGround) {
  PlanarConfig c;
  c.T_body_cam = SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.0, 0.0, 0.5));  // looking up
  PlanarGround g;
  const Status s = g.configure(c, true, halfCamera());
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("T_body_cam"), std::string::npos) << s.message();
  c.T_body_cam = SE3();  // not given: straight down, but then the height must be
  EXPECT_NE(g.configure(c, true, halfCamera()).message().find("camera_height_m"), std::string::npos);
  c.camera_height_m = 0.4;
  EXPECT_TRUE(g.configure(c, true, halfCamera()).isOk());
}

}  // namespace
}  // namespace flyvo::frontend
