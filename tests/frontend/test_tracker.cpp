#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/frontend/tracker.h"
#include "frame_cache.h"
#include "ground_truth_depth.h"
#include "terrain_scene.h"

namespace flyvo::frontend {
namespace {

constexpr int kFrames = 90;
constexpr std::int64_t kDtNs = 14'285'714;  // 70 Hz

// A gentle survey leg over the ground at about 2.5 m: 1.2 cm per frame forward, with
// sway, height change and small attitude oscillations.
SE3 truePose(int k) {
  const double s = static_cast<double>(k);
  const Eigen::Vector3d p(0.012 * s, 0.15 * std::sin(0.05 * s), 2.5 + 0.1 * std::sin(0.03 * s));
  return testsupport::downwardPose(p, 0.04 * std::sin(0.07 * s), 0.03 * std::cos(0.05 * s), 0.1 * std::sin(0.02 * s));
}

class GroundTruthDepth : public testsupport::GroundPlaneDepth {
 public:
  explicit GroundTruthDepth(const CameraModel& cam) : GroundPlaneDepth(cam, truePose, kDtNs) {}
};

class TrackerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cam_ = new CameraModel(testsupport::testCamera(376, 240));
    images_ = new std::vector<Image8>(kFrames, Image8(cam_->width, cam_->height));
    const auto render = [] {
      for (int k = 0; k < kFrames; ++k)
        testsupport::renderGround(*cam_, truePose(k), &(*images_)[static_cast<std::size_t>(k)]);
    };
#ifdef FLYVO_UNDER_EMULATION
    // The render is most of each case's time under qemu: the cases share it.
    if (testsupport::readOrRenderFrames(FLYVO_TEST_WORK_DIR "/tracker_frames", images_, render)) return;
#endif
    render();
  }
  static void TearDownTestSuite() {
    delete images_;
    delete cam_;
  }
  static TrackerConfig config() {
    TrackerConfig c;
    c.pyramid_levels = 4;
    c.align.max_level = 3;
    c.align.min_level = 1;
    c.reproject.cell_px = 24;
    c.reproject.max_features = 120;
    c.detector.cell_px = 20;
    c.detector.max_corners = 200;
    c.detector.levels = 2;
    c.min_init_points = 40;
    c.min_inliers = 25;
    return c;
  }
  static ImageView8 frame(int k) { return std::as_const((*images_)[static_cast<std::size_t>(k)]).view(); }
  static std::int64_t stamp(int k) { return static_cast<std::int64_t>(k) * kDtNs; }

  static CameraModel* cam_;
  static std::vector<Image8>* images_;
};
CameraModel* TrackerTest::cam_ = nullptr;
std::vector<Image8>* TrackerTest::images_ = nullptr;

TEST_F(TrackerTest, TracksRenderedSurveyWithGroundTruthDepth) {
  Tracker tracker;
  ASSERT_TRUE(tracker.configure(config(), *cam_).isOk());
  const GroundTruthDepth depth(*cam_);
  tracker.setDepthSource(&depth);
  const SE3 T_w0 = truePose(0);
  int tracked = 0, keyframes = 0;
  double max_err = 0.0, max_rot_deg = 0.0, sq_err = 0.0;
  long news_after_warmup = 0;
  for (int k = 0; k < kFrames; ++k) {
    const auto before = testsupport::processAllocs().allocations;
    const FrameResult r = tracker.processFrame(frame(k), stamp(k));
    if (k >= 5) news_after_warmup += static_cast<long>(testsupport::processAllocs().allocations - before);
    ASSERT_TRUE(r.pose_valid) << "frame " << k << " state " << trackingStateName(r.state) << " inliers " << r.n_inliers
                              << " matches " << r.n_matches;
    EXPECT_EQ(r.state, TrackingState::kTracking);
    ++tracked;
    keyframes += r.is_keyframe ? 1 : 0;
    const SE3 truth = T_w0.inverse() * truePose(k);  // the tracker's world is the first camera
    const SE3 err = truth.inverse() * r.T_w_c;
    const double e = (r.T_w_c.translation() - truth.translation()).norm();
    max_err = std::max(max_err, e);
    sq_err += e * e;
    max_rot_deg = std::max(max_rot_deg, logSO3(err.unitQuaternion()).norm() * 57.29577951308232);
    if (k > 0) {
      EXPECT_GE(r.n_inliers, 60) << "frame " << k;
    }
  }
  const double path = 0.012 * (kFrames - 1);
  const double rmse = std::sqrt(sq_err / kFrames);
  std::printf(
      "tracked %d/%d, keyframes %d, position RMSE %.4f m (%.2f%% of %.2f m, no alignment), max %.4f m, "
      "max rotation error %.3f deg\n",
      tracked, kFrames, keyframes, rmse, 100.0 * rmse / path, path, max_err, max_rot_deg);
  // The bar is ATE RMSE after Sim(3) alignment <= 0.5% of the path; the error before
  // any alignment (the first pose is anchored to the truth) can only be larger.
  EXPECT_LT(rmse, 0.005 * path);
  EXPECT_LT(max_err, 0.01 * path);
  EXPECT_LT(max_rot_deg, 0.3);
  EXPECT_GE(keyframes, 3);
  EXPECT_EQ(news_after_warmup, 0) << "the per-frame path allocated";
}

TEST_F(TrackerTest, SameInputSameOutputBitForBit) {
  std::vector<SE3> a, b;
  for (std::vector<SE3>* out : {&a, &b}) {
    Tracker tracker;
    ASSERT_TRUE(tracker.configure(config(), *cam_).isOk());
    const GroundTruthDepth depth(*cam_);
    tracker.setDepthSource(&depth);
    for (int k = 0; k < 40; ++k) out->push_back(tracker.processFrame(frame(k), stamp(k)).T_w_c);
  }
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].translation(), b[k].translation()) << k;
    ASSERT_EQ(a[k].unitQuaternion().coeffs(), b[k].unitQuaternion().coeffs()) << k;
  }
}

TEST_F(TrackerTest, BlankFrameIsLostThenReinitialises) {
  Tracker tracker;
  ASSERT_TRUE(tracker.configure(config(), *cam_).isOk());
  const GroundTruthDepth depth(*cam_);
  tracker.setDepthSource(&depth);
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(tracker.processFrame(frame(k), stamp(k)).pose_valid);
  Image8 blank(cam_->width, cam_->height);
  std::fill(blank.data(), blank.data() + cam_->width * cam_->height, std::uint8_t{90});
  const FrameResult lost = tracker.processFrame(std::as_const(blank).view(), stamp(10));
  EXPECT_EQ(lost.state, TrackingState::kLost);
  EXPECT_FALSE(lost.pose_valid);
  const FrameResult again = tracker.processFrame(frame(11), stamp(11));
  EXPECT_EQ(again.state, TrackingState::kTracking);
  EXPECT_TRUE(again.pose_valid);
  EXPECT_TRUE(again.is_keyframe);
}

TEST_F(TrackerTest, WithoutDepthSourceStaysInitialising) {
  Tracker tracker;
  ASSERT_TRUE(tracker.configure(config(), *cam_).isOk());
  for (int k = 0; k < 3; ++k) {
    const FrameResult r = tracker.processFrame(frame(k), stamp(k));
    EXPECT_EQ(r.state, TrackingState::kInitialising);
    EXPECT_FALSE(r.pose_valid);
  }
}

// The monocular path: a map from given points (as the two-view initialiser would give), no
// depth source, so every later point must come from the depth filter.
TEST_F(TrackerTest, DepthFilterAddsPointsWithoutDepthSource) {
  Tracker tracker;
  ASSERT_TRUE(tracker.configure(config(), *cam_).isOk());
  auto mapper =
      mapping::SyncMapperLink::create(config().mapperConfig(tracker.trackingCamera()), tracker.trackingCamera());
  ASSERT_TRUE(mapper.isOk()) << mapper.status().toString();
  tracker.setMapperLink(mapper->get());
  const SE3 T_w0 = truePose(0);
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
  for (int v = 20; v < cam_->height - 20; v += 24) {
    for (int u = 20; u < cam_->width - 20; u += 24) {
      Eigen::Vector3d p;
      if (testsupport::rayToGround(*cam_, T_w0, u, v, &p) <= 0.0) continue;
      px.emplace_back(static_cast<float>(u), static_cast<float>(v));
      p_w.push_back(T_w0.inverse() * p);  // the tracker's world is the first camera
    }
  }
  const Status init = tracker.initialiseFromPoints(frame(0), stamp(0), SE3(), px, p_w);
  ASSERT_TRUE(init.isOk()) << init.toString();
  double sq_err = 0.0;
  for (int k = 1; k < kFrames; ++k) {
    const FrameResult r = tracker.processFrame(frame(k), stamp(k));
    ASSERT_TRUE(r.pose_valid) << "frame " << k << " inliers " << r.n_inliers << " seeds " << tracker.activeSeeds();
    const SE3 truth = T_w0.inverse() * truePose(k);
    sq_err += (r.T_w_c.translation() - truth.translation()).squaredNorm();
  }
  const double path = 0.012 * (kFrames - 1);
  const double rmse = std::sqrt(sq_err / (kFrames - 1));
  std::printf("depth filter: %d points converged, %d seeds active, position RMSE %.4f m (%.2f%% of %.2f m)\n",
              tracker.convergedPoints(), tracker.activeSeeds(), rmse, 100.0 * rmse / path, path);
  EXPECT_GT(tracker.convergedPoints(), 20);
  EXPECT_LT(rmse, 0.005 * path);
}

TEST(TrackerConfigTest, AcceptsDistortionRejectsBadLevels) {
  Tracker tracker;
  CameraModel cam = testsupport::testCamera();
  cam.distortion = DistortionModel::kRadTan;
  cam.d = {-0.28, 0.07, 2e-4, 2e-5};
  TrackerConfig resampled;
  resampled.resample_to_pinhole = true;
  ASSERT_TRUE(tracker.configure(resampled, cam).isOk());
  // Resampled to pinhole: the front end works in the lens-free camera.
  EXPECT_EQ(tracker.trackingCamera().distortion, DistortionModel::kNone);
  EXPECT_EQ(tracker.trackingCamera().fx, cam.fx);
  ASSERT_TRUE(tracker.configure(TrackerConfig{}, cam).isOk());
  // Tracked on the raw image by default: the front end works in the configured camera.
  EXPECT_EQ(tracker.trackingCamera().distortion, DistortionModel::kRadTan);
  EXPECT_EQ(tracker.trackingCamera().d, cam.d);
  TrackerConfig c;
  c.align.max_level = 5;
  const Status s = tracker.configure(c, testsupport::testCamera());
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("align.max_level"), std::string::npos);
}

// The same flight seen through an EuRoC-like radtan lens: tracked on the raw image (and, for
// comparison, resampled to pinhole first), it must keep the pinhole run's accuracy.
class GroundTruthDepthDistorted : public testsupport::GroundPlaneDepth {
 public:
  explicit GroundTruthDepthDistorted(const CameraModel& cam) : GroundPlaneDepth(cam, truePose, kDtNs, true) {}
};

// Under qemu the first 30 frames of the 60: rendering the distorted frames (one process only,
// so there is no render to share) was most of its 103 s there. The bounds are relative to the
// path flown, the allocation check starts at frame 5, as natively.
TEST_F(TrackerTest, TracksThroughRadTanDistortion) {
  CameraModel cam = *cam_;
  cam.distortion = DistortionModel::kRadTan;
  cam.d = {-0.28, 0.07, 2e-4, 2e-5};
#ifdef FLYVO_UNDER_EMULATION
  constexpr int kN = 30;
#else
  constexpr int kN = 60;
#endif
  std::vector<Image8> images(kN);
  for (int k = 0; k < kN; ++k)
    testsupport::renderGroundDistorted(cam, truePose(k), &images[static_cast<std::size_t>(k)]);
  const GroundTruthDepthDistorted depth(cam);
  for (const bool resample : {false, true}) {
    SCOPED_TRACE(resample ? "resampled to pinhole" : "raw image");
    TrackerConfig tc = config();
    tc.resample_to_pinhole = resample;
    Tracker tracker;
    ASSERT_TRUE(tracker.configure(tc, cam).isOk());
    tracker.setDepthSource(&depth);
    const SE3 T_w0 = truePose(0);
    double sq_err = 0.0, max_rot_deg = 0.0;
    long news_after_warmup = 0;
    for (int k = 0; k < kN; ++k) {
      const auto before = testsupport::processAllocs().allocations;
      const FrameResult r = tracker.processFrame(std::as_const(images[static_cast<std::size_t>(k)]).view(), stamp(k));
      if (k >= 5) news_after_warmup += static_cast<long>(testsupport::processAllocs().allocations - before);
      ASSERT_TRUE(r.pose_valid) << "frame " << k << " inliers " << r.n_inliers;
      const SE3 truth = T_w0.inverse() * truePose(k);
      sq_err += (r.T_w_c.translation() - truth.translation()).squaredNorm();
      max_rot_deg =
          std::max(max_rot_deg, logSO3((truth.inverse() * r.T_w_c).unitQuaternion()).norm() * 57.29577951308232);
    }
    const double path = 0.012 * (kN - 1);
    const double rmse = std::sqrt(sq_err / kN);
    std::printf("radtan, %s: position RMSE %.4f m (%.2f%% of %.2f m), max rotation error %.3f deg\n",
                resample ? "resampled" : "raw", rmse, 100.0 * rmse / path, path, max_rot_deg);
    EXPECT_LT(rmse, 0.005 * path);
    EXPECT_LT(max_rot_deg, 0.3);
    EXPECT_EQ(news_after_warmup, 0) << "no allocation per frame";
  }
}

// Hovering at 2.5 m and tilting forward in place: the view moves over the ground while the
// camera does not. The distance alone never asks for a second keyframe; the turn of the
// optical axis does, once it passes keyframe_distance_ratio / keyframe_rotation_weight radians.
SE3 tiltPose(int k) { return testsupport::downwardPose(Eigen::Vector3d(0.0, 0.0, 2.5), 0.0, 0.006 * k); }

TEST(TrackerKeyframeTest, TurnInPlaceMakesKeyframesOnlyWithRotationWeight) {
  constexpr int kTiltFrames = 40;  // 0.23 rad in all
  const CameraModel cam = testsupport::testCamera(376, 240);
  std::vector<Image8> images(kTiltFrames, Image8(cam.width, cam.height));
  for (int k = 0; k < kTiltFrames; ++k)
    testsupport::renderGround(cam, tiltPose(k), &images[static_cast<std::size_t>(k)]);
  const testsupport::GroundPlaneDepth depth(cam, tiltPose, kDtNs);
  int keyframes[2] = {0, 0};
  for (int with_rotation = 0; with_rotation < 2; ++with_rotation) {
    TrackerConfig c;
    c.pyramid_levels = 4;
    c.align.max_level = 3;
    c.detector.cell_px = 20;
    c.detector.max_corners = 200;
    c.min_init_points = 40;
    c.min_inliers = 25;
    c.keyframe_distance_ratio = 0.08;
    c.keyframe_rotation_weight = with_rotation;
    Tracker tracker;
    ASSERT_TRUE(tracker.configure(c, cam).isOk());
    tracker.setDepthSource(&depth);
    for (int k = 0; k < kTiltFrames; ++k) {
      const FrameResult r = tracker.processFrame(std::as_const(images[static_cast<std::size_t>(k)]).view(), k * kDtNs);
      ASSERT_TRUE(r.pose_valid) << "frame " << k << " rotation weight " << with_rotation;
      keyframes[with_rotation] += r.is_keyframe ? 1 : 0;
    }
  }
  EXPECT_EQ(keyframes[0], 1);  // the bootstrap keyframe
  // 0.23 rad at 0.08 rad a keyframe: two more at least.
  EXPECT_GE(keyframes[1], 3);
}

}  // namespace
}  // namespace flyvo::frontend
