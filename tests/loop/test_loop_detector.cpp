// The loop detector on rendered terrain (exact map points from the renderer's depth): the
// second lap of `revisit`, its odometry world moved by a known similarity (drift), closes
// loops onto the first whose relative poses agree with the truth; a second lap over
// never-mapped terrain closes none; adding keyframes allocates nothing; bad settings are named.

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "alloc_counter.h"
#include "flyvo/loop/loop_closure.h"
#include "flyvo/loop/loop_detector.h"
#include "flyvo/synth/synth.h"
#include "reloc_data_util.h"
#include "reloc_map_util.h"

namespace flyvo::loop {
namespace {

using reloc::testing::RenderedKeyframe;
using reloc::testing::shippedVocabulary;

constexpr std::uint64_t kMappedSeed = 21;
constexpr std::uint64_t kUnmappedSeed = 22;
constexpr int kPoints = 300;
constexpr int kLapKeyframes = 12;  // one a second from t = 0 and from t = 30 s (the second lap)

// The drift of the second lap's odometry world: 4 % scale, 3 deg of yaw, half a metre.
Sim3 drift() {
  return Sim3(Eigen::Quaterniond(Eigen::AngleAxisd(3.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(0.5, -0.3, 0.1), 1.04);
}

RenderedKeyframe drifted(const RenderedKeyframe& kf, const Sim3& D) {
  RenderedKeyframe out = kf;
  out.T_w_c = D.applyToPose(kf.T_w_c);
  for (Eigen::Vector3d& p : out.p_w) p = D * p;
  return out;
}

class LoopDetectorRevisit : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    camera_ = reloc::testing::pinholeCamera();
    const synth::Scenario scenario(synth::ScenarioKind::kRevisit);
    auto mapped = reloc::testing::World::make(kMappedSeed, camera_);
    auto unmapped = reloc::testing::World::make(kUnmappedSeed, camera_);
    ASSERT_TRUE(mapped && unmapped);
    first_ = new std::vector<RenderedKeyframe>(kLapKeyframes);
    second_ = new std::vector<RenderedKeyframe>(kLapKeyframes);
    unseen_ = new std::vector<RenderedKeyframe>(kLapKeyframes);
    for (int i = 0; i < kLapKeyframes; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const double t1 = i, t2 = 30.0 + i;
      ASSERT_TRUE(mapped->keyframe(t1, scenario.T_w_c(t1), kPoints, &(*first_)[k]));
      ASSERT_TRUE(mapped->keyframe(t2, scenario.T_w_c(t2), kPoints, &(*second_)[k]));
      ASSERT_TRUE(unmapped->keyframe(t2, scenario.T_w_c(t2), kPoints, &(*unseen_)[k]));
    }
  }
  static void TearDownTestSuite() {
    delete first_;
    delete second_;
    delete unseen_;
  }

  static LoopDetectorConfig config() {
    LoopDetectorConfig c;
    c.exclude_recent_keyframes = 5;
    c.exclude_recent_s = 10.0;
    return c;
  }

  // The first lap, then `lap` drifted; returns the accepted loops.
  static std::vector<LoopResult> run(const std::vector<RenderedKeyframe>& lap) {
    auto d = LoopDetector::create(config(), shippedVocabulary(), camera_);
    EXPECT_TRUE(d) << d.status().toString();
    std::vector<LoopResult> loops;
    if (!d) return loops;
    std::int64_t id = 0;
    const auto add = [&](const RenderedKeyframe& kf) {
      const LoopResult r =
          (*d)->addKeyframe(id++, static_cast<std::int64_t>(kf.t_s * 1e9), kf.image.view(), kf.T_w_c, kf.px, kf.p_w);
      if (r.accepted) loops.push_back(r);
    };
    for (const RenderedKeyframe& kf : *first_) add(kf);
    for (const RenderedKeyframe& kf : lap) add(drifted(kf, drift()));
    return loops;
  }

  static inline CameraModel camera_;
  static inline std::vector<RenderedKeyframe>* first_ = nullptr;
  static inline std::vector<RenderedKeyframe>* second_ = nullptr;
  static inline std::vector<RenderedKeyframe>* unseen_ = nullptr;
};

// Each accepted loop's edge S_mc_qc puts the query camera where it truly is relative to the
// match (the drift cancels), within the bound: 5 % of the keyframes' distance plus
// 5 cm, 2 deg; S_match_query undoes the drift's scale.
TEST_F(LoopDetectorRevisit, SecondLapClosesLoopsThatAgreeWithTheTruth) {
  const std::vector<LoopResult> loops = run(*second_);
  ASSERT_GE(loops.size(), 3u);
  for (const LoopResult& l : loops) {
    ASSERT_LT(l.match_id, kLapKeyframes) << "keyframe " << l.query_id;
    const SE3& T_w_m = (*first_)[static_cast<std::size_t>(l.match_id)].T_w_c;
    const SE3& T_w_q = (*second_)[static_cast<std::size_t>(l.query_id - kLapKeyframes)].T_w_c;
    const SE3 truth = T_w_m.inverse() * T_w_q;
    const double distance = truth.translation().norm();
    const double position_error = (l.S_mc_qc.translation() - truth.translation()).norm();
    const double rotation_error =
        logSO3(l.S_mc_qc.unitQuaternion().conjugate() * truth.unitQuaternion()).norm() * 180.0 / M_PI;
    EXPECT_LT(position_error, 0.05 * distance + 0.05) << l.query_id << " -> " << l.match_id;
    EXPECT_LT(rotation_error, 2.0) << l.query_id << " -> " << l.match_id;
    EXPECT_NEAR(l.S_match_query.scale(), 1.0 / drift().scale(), 0.01);
    // The query camera's units are the drifted world's: the edge carries the scale back.
    EXPECT_NEAR(l.S_mc_qc.scale(), 1.0 / drift().scale(), 0.01);
    EXPECT_GE(l.inliers, config().min_inliers);
    EXPECT_LE(l.rms_px, config().max_rms_px);
    EXPECT_GT(l.information.trace(), 0.0);
  }
}

TEST_F(LoopDetectorRevisit, NeverSeenTerrainClosesNoLoop) { EXPECT_TRUE(run(*unseen_).empty()); }

// After create(), adding keyframes (the database query, consistency and Sim(3) verification
// included) allocates nothing, with evictions: 24 keyframes into 16 slots.
TEST_F(LoopDetectorRevisit, AddKeyframeAllocatesNothing) {
  LoopDetectorConfig c = config();
  c.max_keyframes = 16;
  c.exclude_recent_keyframes = 2;
  c.exclude_recent_s = 2.0;
  auto d = LoopDetector::create(c, shippedVocabulary(), camera_);
  ASSERT_TRUE(d) << d.status().toString();
  std::int64_t id = 0;
  std::uint64_t verifications = 0;
  for (const auto* lap : {first_, second_}) {
    for (const RenderedKeyframe& kf : *lap) {
      const RenderedKeyframe k = drifted(kf, drift());
      testsupport::AllocWatch w;
      (void)(*d)->addKeyframe(id, static_cast<std::int64_t>(kf.t_s * 1e9), k.image.view(), k.T_w_c, k.px, k.p_w);
      EXPECT_EQ(w.allocations(), 0u) << "keyframe " << id;
      ++id;
    }
    verifications = (*d)->stats().verifications;
  }
  EXPECT_EQ((*d)->size(), 16);
  EXPECT_GT(verifications, 0u);  // the verification ran inside the watched calls
}

TEST(LoopDetectorCreate, BadSettingsAreNamed) {
  LoopDetectorConfig c;
  c.min_keyframe_points = c.max_points_per_keyframe + 1;
  auto d = LoopDetector::create(c, shippedVocabulary(), reloc::testing::pinholeCamera());
  ASSERT_FALSE(d);
  EXPECT_NE(d.status().message().find("loop_closure.min_keyframe_points"), std::string::npos) << d.status().message();
  c = LoopDetectorConfig{};
  c.max_points_per_keyframe = 1000;
  c.descriptors_per_keyframe = 1000;
  d = LoopDetector::create(c, shippedVocabulary(), reloc::testing::pinholeCamera());
  ASSERT_FALSE(d);
  EXPECT_NE(d.status().message().find("max_points_per_keyframe"), std::string::npos) << d.status().message();
  EXPECT_FALSE(LoopDetector::create(LoopDetectorConfig{}, reloc::Vocabulary(), reloc::testing::pinholeCamera()));
}

}  // namespace
}  // namespace flyvo::loop
