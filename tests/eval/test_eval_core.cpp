// Association, alignment, ATE/RPE and scale on synthetic trajectories with known answers.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "eval_test_util.h"
#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

using testing::applyInverse;
using testing::helix;
using testing::kDeg;
using testing::makeSim3;
using testing::rotationAngle;

Trajectory stamps(const std::vector<std::int64_t>& t_ns) {
  Trajectory out;
  for (std::int64_t t : t_ns) out.push_back({t, SE3()});
  return out;
}

std::vector<SE3> poses(const Trajectory& traj) {
  std::vector<SE3> out;
  for (const StampedPose& p : traj) out.push_back(p.T_w_c);
  return out;
}

// The ground truth moved by S^-1, so that aligning it back must find S.
Trajectory transformed(const Trajectory& gt, const Sim3Transform& S) {
  Trajectory out = gt;
  for (StampedPose& p : out) p.T_w_c = applyInverse(S, p.T_w_c);
  return out;
}

EvalOptions aligned(AlignMode mode) {
  EvalOptions opt;
  opt.alignment.mode = mode;
  return opt;
}

// A straight line along x, one metre per pose.
Trajectory line(int n) {
  Trajectory out;
  for (int i = 0; i < n; ++i) {
    out.push_back(
        {1'000'000'000LL + 100'000'000LL * i, SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(i, 0.0, 0.0))});
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Association

TEST(EvalAssociate, NearestWithinTolerance) {
  // Ground truth every 10 ms; estimates at assorted offsets from it, tolerance 2 ms.
  const std::int64_t ms = 1'000'000;
  const Trajectory gt = stamps({100 * ms, 110 * ms, 120 * ms, 130 * ms, 140 * ms, 150 * ms});
  const Trajectory est = stamps({100 * ms + 256,       // EuRoC-style float rounding: matches gt 0
                                 110 * ms - 256,       // gt 1
                                 121 * ms + ms / 2,    // 1.5 ms after gt 2: matches
                                 132 * ms + 100,       // 2.0001 ms after gt 3: rejected
                                 136 * ms,             // 4 ms before gt 4: rejected
                                 150 * ms - 2 * ms});  // exactly at the tolerance: matches gt 5
  AssociationOptions opt;
  opt.max_dt_ns = 2 * ms;
  Result<Association> a = associate(est, gt, opt);
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  ASSERT_EQ(a->pairs.size(), 4u);
  const int want_est[] = {0, 1, 2, 5};
  const int want_gt[] = {0, 1, 2, 5};
  const std::int64_t want_dt[] = {256, -256, ms + ms / 2, -2 * ms};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(a->pairs[static_cast<std::size_t>(i)].est_index, want_est[i]) << i;
    EXPECT_EQ(a->pairs[static_cast<std::size_t>(i)].gt_index, want_gt[i]) << i;
    EXPECT_EQ(a->pairs[static_cast<std::size_t>(i)].dt_ns, want_dt[i]) << i;
  }
  EXPECT_EQ(a->max_abs_dt_ns, 2 * ms);
}

TEST(EvalAssociate, DenseEstimateKeepsClosestPerGroundTruthPose) {
  const std::int64_t ms = 1'000'000;
  const Trajectory gt = stamps({100 * ms, 200 * ms});
  const Trajectory est = stamps({97 * ms, 99 * ms, 102 * ms, 199 * ms, 203 * ms});
  AssociationOptions opt;
  opt.max_dt_ns = 5 * ms;
  Result<Association> a = associate(est, gt, opt);
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  ASSERT_EQ(a->pairs.size(), 2u);
  EXPECT_EQ(a->pairs[0].est_index, 1);
  EXPECT_EQ(a->pairs[0].gt_index, 0);
  EXPECT_EQ(a->pairs[1].est_index, 3);
  EXPECT_EQ(a->pairs[1].gt_index, 1);
}

TEST(EvalAssociate, NoOverlapNamesBothRanges) {
  const Trajectory gt = stamps({1'000'000'000, 2'000'000'000});
  const Trajectory est = stamps({5'000'000'000, 6'000'000'000});
  Result<Association> a = associate(est, gt, {});
  ASSERT_FALSE(a.isOk());
  const std::string& msg = a.status().message();
  EXPECT_NE(msg.find("no time overlap"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[5.000000 s, 6.000000 s]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[1.000000 s, 2.000000 s]"), std::string::npos) << msg;
}

TEST(EvalAssociate, OverlapButNothingWithinTolerance) {
  const std::int64_t ms = 1'000'000;
  const Trajectory gt = stamps({0, 100 * ms, 200 * ms});
  const Trajectory est = stamps({50 * ms, 150 * ms});
  Result<Association> a = associate(est, gt, {});  // default 10 ms
  ASSERT_FALSE(a.isOk());
  EXPECT_NE(a.status().message().find("within 10000000 ns"), std::string::npos) << a.status().message();
}

TEST(EvalAssociate, RejectsUnsortedAndEmpty) {
  const Trajectory gt = stamps({0, 10, 20, 30});
  Result<Association> a = associate(stamps({0, 10, 20, 20}), gt, {});
  ASSERT_FALSE(a.isOk());
  EXPECT_NE(a.status().message().find("estimate: timestamps not strictly increasing at pose 3"), std::string::npos)
      << a.status().message();
  EXPECT_FALSE(associate({}, gt, {}).isOk());
  EXPECT_FALSE(associate(gt, {}, {}).isOk());
}

// ---------------------------------------------------------------------------------------------
// Alignment

TEST(EvalAlign, Sim3AndSe3RecoverAnExactTransform) {
  const Trajectory gt = helix(200);
  for (AlignMode mode : {AlignMode::kSim3, AlignMode::kSE3}) {
    const double scale = mode == AlignMode::kSim3 ? 2.7 : 1.0;
    const Sim3Transform S = makeSim3({0.3, -1.1, 0.7}, {4.0, -2.0, 1.5}, scale);
    std::vector<SE3> est;
    for (const StampedPose& p : gt) est.push_back(applyInverse(S, p.T_w_c));
    Result<Alignment> a = align(est, poses(gt), {mode, 0});
    ASSERT_TRUE(a.isOk()) << a.status().toString();
    EXPECT_EQ(a->poses_used, 200);
    EXPECT_NEAR(a->T_gt_est.scale, scale, 1e-9 * scale) << alignModeName(mode);
    EXPECT_LT(rotationAngle(a->T_gt_est.R_gt_est.transpose() * S.R_gt_est), 1e-9);
    EXPECT_LT((a->T_gt_est.t_gt_est - S.t_gt_est).norm(), 1e-8);
  }
}

TEST(EvalAlign, Se3DoesNotInventScale) {
  // A monocular estimate at half scale: se3 must keep scale 1 and leave the error visible.
  const Trajectory gt = helix(200);
  const Sim3Transform S = makeSim3({0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, 2.0);
  Result<Metrics> m = evaluate(transformed(gt, S), gt, aligned(AlignMode::kSE3));
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_EQ(m->alignment.T_gt_est.scale, 1.0);
  EXPECT_GT(m->ate_position_m.rmse, 1.0);
  EXPECT_NEAR(m->sim3_scale, 2.0, 1e-9);             // still reported
  EXPECT_NEAR(m->scale_error_percent, -50.0, 1e-7);  // the estimate is half the size
}

TEST(EvalAlign, PosYawRecoversYawAndTranslation) {
  const Trajectory gt = helix(200);
  const Sim3Transform S = makeSim3({0.0, 0.0, 0.8}, {1.0, 2.0, -3.0}, 1.0);
  std::vector<SE3> est;
  for (const StampedPose& p : gt) est.push_back(applyInverse(S, p.T_w_c));
  Result<Alignment> a = align(est, poses(gt), {AlignMode::kPosYaw, 0});
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  EXPECT_LT(rotationAngle(a->T_gt_est.R_gt_est.transpose() * S.R_gt_est), 1e-9);
  EXPECT_LT((a->T_gt_est.t_gt_est - S.t_gt_est).norm(), 1e-9);
  EXPECT_EQ(a->T_gt_est.scale, 1.0);

  // A tilt (rotation about x) is not a yaw: posyaw must not absorb it, so errors remain.
  const Sim3Transform tilt = makeSim3({0.2, 0.0, 0.0}, {0.0, 0.0, 0.0}, 1.0);
  Result<Metrics> m = evaluate(transformed(gt, tilt), gt, aligned(AlignMode::kPosYaw));
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_GT(m->ate_rotation_deg.min, 11.0);  // 0.2 rad = 11.46 deg at every pose
}

TEST(EvalAlign, FirstNUsesOnlyThosePoses) {
  // The estimate follows S^-1(gt) for 30 poses, then jumps 0.5 m up and stays offset.
  const Trajectory gt = helix(150);
  const Sim3Transform S = makeSim3({0.1, 0.2, -0.4}, {3.0, 0.0, -1.0}, 1.6);
  Trajectory est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) {
    SE3 T = gt[i].T_w_c;
    if (i >= 30) T.translation() += Eigen::Vector3d(0.0, 0.0, 0.5);
    est[i].T_w_c = applyInverse(S, T);
  }
  EvalOptions opt;
  opt.alignment = {AlignMode::kSim3, 30};
  Result<Metrics> m = evaluate(est, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_EQ(m->alignment.poses_used, 30);
  EXPECT_NEAR(m->alignment.T_gt_est.scale, 1.6, 1e-9);
  EXPECT_LT(rotationAngle(m->alignment.T_gt_est.R_gt_est.transpose() * S.R_gt_est), 1e-9);
  for (std::size_t i = 0; i < m->errors.size(); ++i) {
    EXPECT_NEAR(m->errors[i].position_error_m, i < 30 ? 0.0 : 0.5, 1e-8) << i;
  }

  // Aligning on everything spreads the jump over all poses instead.
  opt.alignment.first_n = 0;
  Result<Metrics> all = evaluate(est, gt, opt);
  ASSERT_TRUE(all.isOk());
  EXPECT_GT(all->errors[0].position_error_m, 0.05);
  EXPECT_LT(all->ate_position_m.rmse, m->ate_position_m.rmse);
}

TEST(EvalAlign, FirstPoseAlignmentUsesOrientation) {
  const Trajectory gt = helix(50);
  const Sim3Transform S = makeSim3({0.5, 0.4, -0.2}, {1.0, 1.0, 1.0}, 1.0);
  std::vector<SE3> est;
  for (const StampedPose& p : gt) est.push_back(applyInverse(S, p.T_w_c));
  Result<Alignment> a = align(est, poses(gt), {AlignMode::kSE3, 1});
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  EXPECT_EQ(a->poses_used, 1);
  EXPECT_LT(rotationAngle(a->T_gt_est.R_gt_est.transpose() * S.R_gt_est), 1e-9);
  EXPECT_LT((a->T_gt_est.t_gt_est - S.t_gt_est).norm(), 1e-9);

  Result<Alignment> sim = align(est, poses(gt), {AlignMode::kSim3, 1});
  ASSERT_FALSE(sim.isOk());
  EXPECT_NE(sim.status().message().find("scale"), std::string::npos);
  Result<Alignment> too_many = align(est, poses(gt), {AlignMode::kSE3, 51});
  ASSERT_FALSE(too_many.isOk());
  EXPECT_NE(too_many.status().message().find("only 50"), std::string::npos) << too_many.status().message();
}

TEST(EvalAlign, RejectsDegeneratePositions) {
  const Trajectory straight = line(20);
  Result<Alignment> a = align(poses(straight), poses(straight), {AlignMode::kSE3, 0});
  ASSERT_FALSE(a.isOk());
  EXPECT_NE(a.status().message().find("lie on a line"), std::string::npos) << a.status().message();
  // posyaw only needs the yaw, which a line in the xy plane fixes.
  EXPECT_TRUE(align(poses(straight), poses(straight), {AlignMode::kPosYaw, 0}).isOk());

  const std::vector<SE3> still(10, SE3());
  Result<Alignment> b = align(still, still, {AlignMode::kSim3, 0});
  ASSERT_FALSE(b.isOk());
  EXPECT_NE(b.status().message().find("same point"), std::string::npos) << b.status().message();
  EXPECT_FALSE(parseAlignMode("sim(3)").isOk());
  EXPECT_EQ(*parseAlignMode("posyaw"), AlignMode::kPosYaw);
}

// ---------------------------------------------------------------------------------------------
// Metrics

TEST(EvalStats, KnownValues) {
  const ErrorStats s = computeStats({4.0, 1.0, 3.0, 2.0});
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  EXPECT_DOUBLE_EQ(computeStats({3.0, 1.0, 2.0}).median, 2.0);
  EXPECT_TRUE(std::isnan(computeStats({}).rmse));
}

TEST(EvalAte, NoiseOfKnownRmseAfterSim3) {
  const Trajectory gt = helix(400);
  std::vector<Eigen::Vector3d> p;
  for (const StampedPose& s : gt) p.push_back(s.T_w_c.translation());
  const double sigma = 0.07;
  const auto noise = testing::alignmentFreeNoise(p, sigma, true, 11);
  const Sim3Transform S = makeSim3({-0.4, 0.9, 0.3}, {10.0, -5.0, 2.0}, 0.35);
  Trajectory est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) {
    SE3 T = gt[i].T_w_c;
    T.translation() += noise[i];
    est[i].T_w_c = applyInverse(S, T);
  }
  Result<Metrics> m = evaluate(est, gt, {});
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_NEAR(m->ate_position_m.rmse, sigma, 0.01 * sigma);
  EXPECT_NEAR(m->alignment.T_gt_est.scale, 0.35, 1e-3 * 0.35);
  EXPECT_LT(m->ate_rotation_deg.max, 0.01);
  EXPECT_EQ(m->matched, 400);
}

TEST(EvalRpe, ConstantTranslationDrift) {
  // Every step of the estimate is 2 % too long: translation RPE is 2 % at every length, and
  // each frame is 2 cm off.
  const Trajectory gt = line(101);
  Trajectory est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) {
    est[i].T_w_c.translation() = 1.02 * gt[i].T_w_c.translation();
  }
  EvalOptions opt;
  opt.alignment.mode = AlignMode::kNone;
  opt.rpe_lengths_m = {10.0, 50.0};
  Result<Metrics> m = evaluate(est, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  ASSERT_EQ(m->rpe.size(), 2u);
  EXPECT_EQ(m->rpe[0].trans_percent.count, 91);  // starts 0..90 reach 10 m
  EXPECT_EQ(m->rpe[1].trans_percent.count, 51);
  for (const RpeLength& r : m->rpe) {
    EXPECT_NEAR(r.trans_percent.min, 2.0, 1e-9) << r.length_m;
    EXPECT_NEAR(r.trans_percent.max, 2.0, 1e-9) << r.length_m;
    EXPECT_NEAR(r.rot_deg_per_m.max, 0.0, 1e-9) << r.length_m;
  }
  EXPECT_NEAR(m->rpe_frame_trans_m.mean, 0.02, 1e-9);
  EXPECT_NEAR(m->rpe_frame_trans_m.std, 0.0, 1e-9);
}

TEST(EvalRpe, ConstantYawDrift) {
  // The estimate turns 0.5 deg more than the truth at every 1 m step: rotation RPE is
  // 0.5 deg/m at every length and 0.5 deg per frame.
  const Trajectory gt = line(101);
  Trajectory est = gt;
  const SE3 step(expSO3(Eigen::Vector3d(0.0, 0.0, 0.5 * kDeg)), Eigen::Vector3d(1.0, 0.0, 0.0));
  for (std::size_t i = 1; i < est.size(); ++i) est[i].T_w_c = est[i - 1].T_w_c * step;
  EvalOptions opt;
  opt.alignment.mode = AlignMode::kNone;
  opt.rpe_lengths_m = {5.0, 20.0};
  opt.rpe_step = 10;
  Result<Metrics> m = evaluate(est, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  ASSERT_EQ(m->rpe.size(), 2u);
  EXPECT_EQ(m->rpe[0].rot_deg_per_m.count, 10);  // starts 0, 10, .., 90
  EXPECT_EQ(m->rpe[1].rot_deg_per_m.count, 9);   // starts 0, 10, .., 80
  for (const RpeLength& r : m->rpe) {
    EXPECT_NEAR(r.rot_deg_per_m.min, 0.5, 1e-9) << r.length_m;
    EXPECT_NEAR(r.rot_deg_per_m.max, 0.5, 1e-9) << r.length_m;
  }
  EXPECT_NEAR(m->rpe_frame_rot_deg.min, 0.5, 1e-9);
  EXPECT_NEAR(m->rpe_frame_rot_deg.max, 0.5, 1e-9);
  EXPECT_NEAR(m->rpe_frame_trans_m.max, 0.0, 1e-9);  // each step has the right length
}

TEST(EvalRpe, DefaultLengthsScaleWithThePath) {
  const Trajectory gt = line(101);  // 100 m
  EvalOptions opt;
  opt.alignment.mode = AlignMode::kNone;
  Result<Metrics> m = evaluate(gt, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  ASSERT_EQ(m->rpe.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_DOUBLE_EQ(m->rpe[static_cast<std::size_t>(i)].length_m, 10.0 * (i + 1));
  }
  EXPECT_DOUBLE_EQ(m->path_length_m, 100.0);
  EXPECT_NEAR(m->rpe_trans_percent.max, 0.0, 1e-12);
}

TEST(EvalScale, SimScaleAbsorbsUniformScaleButNotDrift) {
  const Trajectory gt = helix(401);
  // Estimate steps are true size for the first half and 20 % longer for the second half.
  Trajectory est = gt;
  for (std::size_t i = 1; i < est.size(); ++i) {
    const double k = i <= 200 ? 1.0 : 1.2;
    est[i].T_w_c.translation() =
        est[i - 1].T_w_c.translation() + k * (gt[i].T_w_c.translation() - gt[i - 1].T_w_c.translation());
  }
  EvalOptions opt;
  opt.scale_segment_m = 0.0;
  Result<Metrics> probe = evaluate(est, gt, opt);
  ASSERT_TRUE(probe.isOk()) << probe.status().toString();
  opt.scale_segment_m = 0.5 * probe->path_length_m;
  Result<Metrics> m = evaluate(est, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  ASSERT_EQ(m->scale_segments.size(), 2u);
  EXPECT_NEAR(m->scale_segments[0].scale, 1.0, 1e-9);
  EXPECT_NEAR(m->scale_segments[1].scale, 1.0 / 1.2, 1e-9);
  EXPECT_NEAR(m->scale_drift_percent, 20.0, 1e-6);

  // A uniformly scaled estimate has no drift and a sim3 scale of exactly 1/k.
  Trajectory big = gt;
  for (StampedPose& p : big) p.T_w_c.translation() *= 3.0;
  Result<Metrics> u = evaluate(big, gt, {});
  ASSERT_TRUE(u.isOk());
  EXPECT_NEAR(u->sim3_scale, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(u->scale_error_percent, 200.0, 1e-9);
  EXPECT_NEAR(u->scale_drift_percent, 0.0, 1e-9);
  EXPECT_EQ(u->scale_segments.size(), 4u);
  EXPECT_NEAR(u->ate_position_m.max, 0.0, 1e-9);
}

TEST(EvalEvaluate, TooFewMatchesIsAnError) {
  const Trajectory gt = helix(100);
  Trajectory est(gt.begin(), gt.begin() + 5);
  Result<Metrics> m = evaluate(est, gt, {});
  ASSERT_FALSE(m.isOk());
  EXPECT_NE(m.status().message().find("too few matches: 5"), std::string::npos) << m.status().message();
}

}  // namespace
}  // namespace flyvo::eval
