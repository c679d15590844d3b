#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "alloc_counter.h"
#include "drift_chain.h"
#include "flyvo/loop/pose_graph.h"

namespace flyvo::loop {
namespace {

using testsupport::DriftChain;
using testsupport::DriftChainSpec;

Matrix7d loopInformation() {
  Vector7d sigma;
  const double deg = std::numbers::pi / 180.0;
  sigma << Eigen::Vector3d::Constant(0.05), Eigen::Vector3d::Constant(0.5 * deg), 0.02;
  return sigma.cwiseInverse().cwiseAbs2().asDiagonal();
}

// Bounded by iterations only, so that a slow machine (qemu, sanitizers) solves the same.
PoseGraphParams untimed() {
  PoseGraphParams p;
  p.max_solver_time_s = 3600.0;
  return p;
}

FrameId idOf(int k) { return FrameId(10 * k + 3); }  // ids need not be dense

// Three loops in every lap after the first.
void feed(PoseGraph& graph, const DriftChain& chain, int laps) {
  ASSERT_TRUE(testsupport::feedChain(graph, chain, laps, 3, loopInformation(), idOf));
}

// ATE of the graph's nodes and of the odometry at the same keyframes.
struct Ates {
  double odometry = 0.0;
  double optimised = 0.0;
};

Ates ates(const PoseGraph& graph, const DriftChain& chain) {
  std::vector<Eigen::Vector3d> odom, opt, truth;
  for (int i = 0; i < graph.size(); ++i) {
    const PoseGraphNode& n = graph.node(i);
    const auto k = static_cast<std::size_t>((n.id.value - 3) / 10);
    odom.push_back(n.T_odom_c.translation());
    opt.push_back(n.S_w_c.translation());
    truth.push_back(chain.T_w_c[k].translation());
  }
  return {testsupport::sim3Ate(odom, truth), testsupport::sim3Ate(opt, truth)};
}

class PoseGraphTest : public ::testing::Test {
 protected:
  static constexpr int kLaps = 4;
  void SetUp() override { chain_ = testsupport::makeDriftChain(DriftChainSpec{}); }
  DriftChain chain_;
};

TEST_F(PoseGraphTest, LoopsUndoScaleAndYawDrift) {
  PoseGraph graph;
  ASSERT_TRUE(graph.configure(untimed()));
  feed(graph, chain_, kLaps);
  EXPECT_EQ(graph.loopCount(), 9);
  const Sim3 first_before = graph.node(0).S_w_c;
  const Result<OptimiseSummary> s = graph.optimise();
  ASSERT_TRUE(s);
  EXPECT_EQ(s->loops_rejected, 0);
  const Ates a = ates(graph, chain_);
  EXPECT_LT(a.optimised, 0.5 * a.odometry) << "odometry ATE " << a.odometry << " m";
  // The oldest node is the gauge.
  EXPECT_LT((graph.node(0).S_w_c.matrix() - first_before.matrix()).norm(), 1e-12);
  // The scale drift is undone: the newest node's scale maps its odometry units back to metres.
  EXPECT_NEAR(graph.node(graph.size() - 1).S_w_c.scale(), 1.0 / chain_.units.back(), 0.05 / chain_.units.back());
}

// A claim that keyframe b (a later lap) is where keyframe a is, though they are far apart.
struct WrongLoop {
  int a = 0;
  int b = 0;
};
constexpr WrongLoop kWrongLoops[] = {{5, 150}, {40, 150}, {70, 260}, {20, 330}};

double optimisedAte(const DriftChain& chain, const PoseGraphParams& params, const WrongLoop* wrong, int* rejected) {
  PoseGraph graph;
  EXPECT_TRUE(graph.configure(params));
  feed(graph, chain, 4);
  if (wrong != nullptr) {
    EXPECT_GT((chain.T_w_c[wrong->b].translation() - chain.T_w_c[wrong->a].translation()).norm(), 10.0);
    EXPECT_TRUE(graph.addLoop(idOf(wrong->a), idOf(wrong->b),
                              Sim3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.3, 0.1, 0.0), 1.0),
                              loopInformation()));
  }
  const Result<OptimiseSummary> s = graph.optimise();
  EXPECT_TRUE(s);
  *rejected = s ? s->loops_rejected : -1;
  return ates(graph, chain).optimised;
}

TEST_F(PoseGraphTest, OneWrongLoopMovesTheResultByLessThanATenth) {
  int rejected = 0;
  const double clean = optimisedAte(chain_, untimed(), nullptr, &rejected);
  EXPECT_EQ(rejected, 0);
  for (const WrongLoop& w : kWrongLoops) {
    const double with_wrong = optimisedAte(chain_, untimed(), &w, &rejected);
    EXPECT_LT(std::abs(with_wrong - clean), 0.1 * clean) << "wrong loop " << w.a << "-" << w.b;
    EXPECT_EQ(rejected, 1) << "wrong loop " << w.a << "-" << w.b;
  }
}

TEST_F(PoseGraphTest, WithoutTheRobustStepsAWrongLoopWouldBendTheMap) {
  // The same check fails when the Huber threshold and the outlier gate are out of reach: the
  // previous test's property comes from them.
  PoseGraphParams trusting = untimed();
  trusting.loop_huber_scale = 1e6;
  trusting.outlier_chi2 = 1e15;
  int rejected = 0;
  const double clean = optimisedAte(chain_, trusting, nullptr, &rejected);
  const double with_wrong = optimisedAte(chain_, trusting, &kWrongLoops[0], &rejected);
  EXPECT_GT(std::abs(with_wrong - clean), 0.1 * clean);
  EXPECT_EQ(rejected, 0);
}

TEST_F(PoseGraphTest, FullGraphStaysBoundedAllocationFreeAndCorrect) {
  PoseGraphParams params = untimed();
  params.max_keyframes = 100;
  params.max_loops = 6;
  PoseGraph graph;
  ASSERT_TRUE(graph.configure(params));
  {
    testsupport::AllocWatch watch;
    feed(graph, chain_, kLaps);
    EXPECT_EQ(watch.allocations(), 0u) << "adding keyframes and loops after configure()";
  }
  EXPECT_EQ(graph.size(), 100);
  EXPECT_EQ(graph.loopCount(), 6);
  // Thinned evenly: the newest and oldest keyframes are held, and no gap is far above the mean.
  EXPECT_EQ(graph.node(0).id, idOf(0));
  EXPECT_EQ(graph.node(graph.size() - 1).id, idOf(chain_.size() - 1));
  std::int64_t max_gap = 0;
  for (int i = 1; i < graph.size(); ++i)
    max_gap = std::max(max_gap, graph.node(i).id.value - graph.node(i - 1).id.value);
  EXPECT_LE(max_gap, 10 * 8) << "keyframes between held nodes at most";
  ASSERT_TRUE(graph.optimise());
  const Ates a = ates(graph, chain_);
  EXPECT_LT(a.optimised, 0.5 * a.odometry) << "odometry ATE " << a.odometry << " m";
}

TEST_F(PoseGraphTest, CorrectionMapsTheNewestOdometryPoseOntoItsNode) {
  PoseGraph graph;
  ASSERT_TRUE(graph.configure(untimed()));
  feed(graph, chain_, kLaps);
  ASSERT_TRUE(graph.optimise());
  const PoseGraphNode& newest = graph.node(graph.size() - 1);
  const Sim3 S_w_odom = graph.correction();
  EXPECT_LT((S_w_odom.applyToPose(newest.T_odom_c).matrix() - newest.S_w_c.toSE3().matrix()).norm(), 1e-9);
  Result<Sim3> pose = graph.pose(newest.id);
  ASSERT_TRUE(pose);
  EXPECT_LT((pose->matrix() - newest.S_w_c.matrix()).norm(), 1e-12);

  // Through the channel, as the tracker reads it.
  CorrectionChannel channel;
  EXPECT_EQ(channel.load().generation, 0u);
  channel.store(Correction::from(S_w_odom, newest.id, newest.t_ns, 1));
  const Correction c = channel.load();
  EXPECT_EQ(c.generation, 1u);
  EXPECT_EQ(c.keyframe, newest.id);
  EXPECT_LT((c.S_w_odom().matrix() - S_w_odom.matrix()).norm(), 1e-12);

  // A keyframe added after the optimisation starts under the same correction.
  const SE3 T_next = newest.T_odom_c * SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.5, 0.0, 0.0));
  ASSERT_TRUE(graph.addKeyframe(FrameId(newest.id.value + 1), newest.t_ns + 1, T_next));
  EXPECT_LT((graph.node(graph.size() - 1).S_w_c.toSE3().matrix() - S_w_odom.applyToPose(T_next).matrix()).norm(), 1e-9);
}

TEST(PoseGraph, RefusesBadInputWithItsReason) {
  PoseGraphParams bad;
  bad.max_keyframes = 2;
  PoseGraph graph;
  const Status s = graph.configure(bad);
  EXPECT_EQ(s.code(), Errc::kInvalid);
  EXPECT_NE(s.message().find("max_keyframes"), std::string::npos) << s.message();

  EXPECT_EQ(graph.addKeyframe(FrameId(1), 0, SE3()).code(), Errc::kInvalid) << "before configure()";
  ASSERT_TRUE(graph.configure(untimed()));
  ASSERT_TRUE(graph.addKeyframe(FrameId(5), 0, SE3()));
  EXPECT_EQ(graph.addKeyframe(FrameId(5), 1, SE3()).code(), Errc::kInvalid) << "ids must increase";
  ASSERT_TRUE(graph.addKeyframe(FrameId(6), 1, SE3()));
  const Status missing = graph.addLoop(FrameId(5), FrameId(9), Sim3(), loopInformation());
  EXPECT_EQ(missing.code(), Errc::kNotFound);
  EXPECT_NE(missing.message().find("keyframe 9"), std::string::npos) << missing.message();
  EXPECT_EQ(graph.addLoop(FrameId(5), FrameId(5), Sim3(), loopInformation()).code(), Errc::kInvalid);
  EXPECT_EQ(graph
                .addLoop(FrameId(5), FrameId(6), Sim3(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), 0.0),
                         loopInformation())
                .code(),
            Errc::kInvalid);
  EXPECT_EQ(graph.pose(FrameId(7)).status().code(), Errc::kNotFound);
}

}  // namespace
}  // namespace flyvo::loop
