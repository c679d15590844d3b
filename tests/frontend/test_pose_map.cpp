#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "flyvo/frontend/pose_optimizer.h"
#include "flyvo/map/map.h"
#include "terrain_scene.h"

namespace flyvo {
namespace {

double rotationDeg(const SE3& T) { return logSO3(T.unitQuaternion()).norm() * 180.0 / 3.14159265358979; }

TEST(PoseOptimizer, RecoversPoseAndFlagsOutliers) {
  const CameraModel cam = testsupport::testCamera();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uu(20.0, 730.0), vv(20.0, 460.0), dd(1.5, 4.0);
  std::normal_distribution<double> noise(0.0, 0.3);
  const SE3 T_w_c = testsupport::downwardPose({0.4, -0.3, 2.5}, 0.1, 0.05, 0.3);
  const SE3 T_c_w_true = T_w_c.inverse();
  std::vector<frontend::PoseObservation> obs;
  for (int i = 0; i < 120; ++i) {
    const double u = uu(rng), v = vv(rng), d = dd(rng);
    const Eigen::Vector3d p_c((u - cam.cx) / cam.fx * d, (v - cam.cy) / cam.fy * d, d);
    frontend::PoseObservation o;
    o.p_w = T_w_c * p_c;
    o.px = Eigen::Vector2d(u + noise(rng), v + noise(rng));
    o.level = i % 3 == 0 ? 1 : 0;
    if (i % 12 == 5) o.px += Eigen::Vector2d(9.0, -7.0);  // 10 outliers
    obs.push_back(o);
  }
  Vector6d d;
  d << 0.05, -0.03, 0.04, 0.02, -0.03, 0.025;
  SE3 T = SE3::exp(d) * T_c_w_true;
  std::vector<std::uint8_t> inlier(obs.size());
  const frontend::PoseRefineStats s = frontend::optimizePose(cam, obs, inlier, frontend::PoseRefineConfig{}, &T);
  const SE3 err = T * T_c_w_true.inverse();
  EXPECT_LT(err.translation().norm(), 0.005);
  EXPECT_LT(rotationDeg(err), 0.1);
  EXPECT_EQ(s.outliers, 10);
  EXPECT_EQ(s.inliers, 110);
  for (std::size_t i = 0; i < obs.size(); ++i) EXPECT_EQ(inlier[i] == 0, i % 12 == 5) << i;
  EXPECT_LT(s.rms_px_after, 0.6);
}

TEST(PoseOptimizer, RefinePointFromThreeViews) {
  const CameraModel cam = testsupport::testCamera();
  const Eigen::Vector3d p_true(0.3, -0.2, 0.05);
  std::vector<frontend::PointObservation> obs;
  for (int k = 0; k < 3; ++k) {
    const SE3 T_w_c = testsupport::downwardPose({0.1 * k, 0.05 * k, 2.4}, 0.0, 0.02 * k, 0.0);
    frontend::PointObservation o;
    o.T_c_w = T_w_c.inverse();
    const Eigen::Vector3d p_c = o.T_c_w * p_true;
    o.px = Eigen::Vector2d(cam.fx * p_c.x() / p_c.z() + cam.cx, cam.fy * p_c.y() / p_c.z() + cam.cy);
    obs.push_back(o);
  }
  Eigen::Vector3d p = p_true + Eigen::Vector3d(0.04, -0.03, 0.08);
  ASSERT_TRUE(frontend::refinePoint(cam, obs, 10, &p));
  EXPECT_LT((p - p_true).norm(), 1e-4);
}

class MapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    map::MapConfig c;
    c.max_keyframes = 3;
    c.max_points = 5;
    c.max_points_per_keyframe = 4;
    c.width = 64;
    c.height = 48;
    c.pyramid_levels = 2;
    ASSERT_TRUE(map_.configure(c).isOk());
    ASSERT_TRUE(pyr_.configure(64, 48, 2).isOk());
    Image8 img(64, 48);
    ASSERT_TRUE(pyr_.build(std::as_const(img).view()).isOk());
  }
  SE3 at(double x) { return SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, 0, 0)); }
  map::Map map_;
  vision::ImagePyramid pyr_;
};

TEST_F(MapTest, CapacitiesAndHandles) {
  const map::KeyframeSlot k0 = map_.addKeyframe(FrameId(1), 10, at(0.0), pyr_);
  ASSERT_TRUE(k0.valid());
  std::vector<map::PointId> ids;
  for (int i = 0; i < 4; ++i) ids.push_back(map_.addPoint({double(i), 0, 1}, k0, {1.0f, 2.0f}, 0));
  EXPECT_EQ(ids, (std::vector<map::PointId>{0, 1, 2, 3}));
  EXPECT_EQ(map_.addPoint({0, 0, 1}, k0, {1, 1}, 0), map::kInvalidId) << "keyframe list is full";
  const map::KeyframeSlot k1 = map_.addKeyframe(FrameId(2), 20, at(1.0), pyr_);
  EXPECT_EQ(map_.addPoint({9, 0, 1}, k1, {1, 1}, 0), 4);
  EXPECT_EQ(map_.addPoint({9, 0, 1}, k1, {1, 1}, 0), map::kInvalidId) << "pool is full";
  EXPECT_TRUE(map_.addObservation(0, k1, {3, 3}, 1));
  EXPECT_FALSE(map_.addObservation(0, k1, {3, 3}, 1)) << "already observed there";
  EXPECT_EQ(map_.point(0).n_obs, 2);
  map_.removePoint(3);
  EXPECT_FALSE(map_.isPoint(3));
  EXPECT_EQ(map_.keyframe(k0).points.size(), 3u);
  EXPECT_EQ(map_.addPoint({7, 0, 1}, k1, {1, 1}, 0), 3) << "freed handle is reused";
}

TEST_F(MapTest, FullWindowDropsFarthestKeyframeAndItsOrphans) {
  const map::KeyframeSlot k0 = map_.addKeyframe(FrameId(1), 10, at(0.0), pyr_);
  const map::KeyframeSlot k1 = map_.addKeyframe(FrameId(2), 20, at(1.0), pyr_);
  const map::KeyframeSlot k2 = map_.addKeyframe(FrameId(3), 30, at(2.0), pyr_);
  const map::PointId shared = map_.addPoint({0, 0, 1}, k0, {1, 1}, 0);
  const map::PointId orphan = map_.addPoint({0, 1, 1}, k0, {1, 1}, 0);
  ASSERT_TRUE(map_.addObservation(shared, k2, {2, 2}, 0));
  EXPECT_EQ(map_.numKeyframes(), 3);
  // A new keyframe at x = 3 makes k0 (x = 0) the farthest.
  const map::KeyframeSlot k3 = map_.addKeyframe(FrameId(4), 40, at(3.0), pyr_);
  EXPECT_EQ(k3, k0) << "k0's slot is reused";
  EXPECT_EQ(map_.numKeyframes(), 3);
  EXPECT_EQ(map_.keyframe(k3).frame_id, FrameId(4));
  EXPECT_FALSE(map_.isPoint(orphan));
  ASSERT_TRUE(map_.isPoint(shared));
  EXPECT_EQ(map_.point(shared).n_obs, 1);
  EXPECT_EQ(map_.point(shared).obs[0].keyframe, k2);
  EXPECT_EQ(map_.nearestKeyframe({1.1, 0, 0}), k1);
}

TEST_F(MapTest, OldestObservationGoesWhenFull) {
  map::MapConfig c = map_.config();
  c.max_keyframes = map::kMaxObservations + 2;
  ASSERT_TRUE(map_.configure(c).isOk());
  std::vector<map::KeyframeSlot> kfs;
  for (int i = 0; i < map::kMaxObservations + 1; ++i) kfs.push_back(map_.addKeyframe(FrameId(i), i, at(i), pyr_));
  const map::PointId p = map_.addPoint({0, 0, 1}, kfs[0], {1, 1}, 0);
  for (int i = 1; i <= map::kMaxObservations; ++i)
    ASSERT_TRUE(map_.addObservation(p, kfs[static_cast<std::size_t>(i)], {1, 1}, 0));
  EXPECT_EQ(map_.point(p).n_obs, map::kMaxObservations);
  EXPECT_EQ(map_.point(p).obs[0].keyframe, kfs[1]);
  EXPECT_TRUE(map_.keyframe(kfs[0]).points.empty());
}

TEST(MapConfigTest, RejectsTooSmallWindow) {
  map::Map m;
  map::MapConfig c;
  c.max_keyframes = 1;
  const Status s = m.configure(c);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("max_keyframes"), std::string::npos);
}

}  // namespace
}  // namespace flyvo
