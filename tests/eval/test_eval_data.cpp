// Accuracy of the evaluation itself on the recorded ground truths: each is compared with a
// copy of itself moved by a known transform and disturbed by noise of known size, so the
// right answer is known exactly.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "data.h"
#include "eval_test_util.h"
#include "flyvo/eval/eval.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/io/trajectory_io.h"

namespace flyvo::eval {
namespace {

using testing::applyInverse;
using testing::dataPath;
using testing::kDeg;
using testing::makeSim3;
using testing::rotationAngle;

struct Disturbed {
  Trajectory estimate;
  double rot_noise_rms_deg = 0.0;
};

// estimate = S^-1 (gt + position noise of RMSE sigma), with each orientation turned by a
// random rotation of 0.5..1.5 deg about a random axis.
Disturbed disturb(const Trajectory& gt, const Sim3Transform& S, double sigma, bool with_scale, std::uint32_t seed) {
  std::vector<Eigen::Vector3d> p;
  for (const StampedPose& s : gt) p.push_back(s.T_w_c.translation());
  const auto noise = testing::alignmentFreeNoise(p, sigma, with_scale, seed);
  std::mt19937 rng(seed + 1);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> angle(0.5 * kDeg, 1.5 * kDeg);
  Disturbed out;
  out.estimate = gt;
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const double phi = angle(rng);
    sum_sq += phi * phi;
    const SE3 T(gt[i].T_w_c.unitQuaternion() * expSO3(phi * axis), gt[i].T_w_c.translation() + noise[i]);
    out.estimate[i].T_w_c = applyInverse(S, T);
  }
  out.rot_noise_rms_deg = std::sqrt(sum_sq / static_cast<double>(gt.size())) / kDeg;
  return out;
}

// What every recovery must show: the alignment undoes S, and the ATE is the noise put in.
void expectRecovered(const Metrics& m, const Sim3Transform& S, double sigma, const Disturbed& d, double t_tol_m) {
  const Sim3Transform& A = m.alignment.T_gt_est;
  EXPECT_LT(rotationAngle(A.R_gt_est.transpose() * S.R_gt_est) / kDeg, 0.01);
  EXPECT_LT((A.t_gt_est - S.t_gt_est).norm(), t_tol_m);
  EXPECT_NEAR(m.ate_position_m.rmse, sigma, 0.01 * sigma);
  EXPECT_NEAR(m.ate_rotation_deg.rmse, d.rot_noise_rms_deg, 0.01 * d.rot_noise_rms_deg);
  std::printf(
      "ATE RMSE %.6f m for %.6f m of noise; rotation RMSE %.6f deg for %.6f deg; "
      "scale %.6f; rotation off by %.2e deg, translation by %.2e m\n",
      m.ate_position_m.rmse, sigma, m.ate_rotation_deg.rmse, d.rot_noise_rms_deg, A.scale,
      rotationAngle(A.R_gt_est.transpose() * S.R_gt_est) / kDeg, (A.t_gt_est - S.t_gt_est).norm());
}

TEST(EvalData, KittiSim3RecoversTransformAndNoiseRmse) {
  FLYVO_REQUIRE_DATA("kitti_odometry_07_first160");
  const std::string root = dataPath("kitti_odometry_07_first160");
  io::TrajectoryReadOptions read;
  read.format = io::TrajectoryFormat::kKitti;
  read.kitti_times_path = root + "/times.txt";
  Result<Trajectory> full = io::readKittiPoses(root + "/poses/07.txt", read);
  ASSERT_TRUE(full.isOk()) << full.status().toString();
  ASSERT_GE(full->size(), 160u);
  const Trajectory gt(full->begin(), full->begin() + 160);

  // A monocular-looking estimate: a tenth of the size, turned and moved.
  const Sim3Transform S = makeSim3({0.4, -0.3, 1.2}, {12.0, -3.0, 7.5}, 10.0);
  const double sigma = 0.30;
  const Disturbed d = disturb(gt, S, sigma, true, 2024);

  EvalOptions opt;
  opt.alignment.mode = AlignMode::kSim3;
  Result<Metrics> m = evaluate(d.estimate, gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_EQ(m->matched, 160);
  EXPECT_NEAR(m->alignment.T_gt_est.scale, 10.0, 1e-3 * 10.0);
  expectRecovered(*m, S, sigma, d, 0.01);
  EXPECT_NEAR(m->path_length_m, 90.6, 0.1);  // SOURCE.md: 90.6 m over frames 0..159
  EXPECT_NEAR(m->sim3_scale, 10.0, 1e-2);
  // Noise of 0.3 m barely moves the stretch scales on a 90 m drive.
  EXPECT_LT(std::abs(m->scale_drift_percent), 2.0);
}

TEST(EvalData, EurocSe3RecoversTransformAndNoiseRmse) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  const std::string path = dataPath("euroc_v1_01_easy_micro/groundtruth/V1_01_easy.csv");
  Result<Trajectory> gt = io::readEurocCsv(path);
  ASSERT_TRUE(gt.isOk()) << gt.status().toString();
  ASSERT_EQ(gt->size(), 2895u);

  const Sim3Transform S = makeSim3({-0.2, 0.1, 2.5}, {-1.0, 4.0, 0.3}, 1.0);
  const double sigma = 0.05;
  const Disturbed d = disturb(*gt, S, sigma, false, 77);

  EvalOptions opt;
  opt.alignment.mode = AlignMode::kSE3;
  Result<Metrics> m = evaluate(d.estimate, *gt, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_EQ(m->matched, 2895);
  EXPECT_EQ(m->alignment.T_gt_est.scale, 1.0);
  expectRecovered(*m, S, sigma, d, 1e-3);
}

TEST(EvalData, EurocCameraStampsMatchGroundTruthWithinNanoseconds) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  // SOURCE.md: 18 of the 95 camera stamps differ from the ground-truth stamps by up to 256 ns.
  const std::string root = dataPath("euroc_v1_01_easy_micro");
  Result<io::TextFile> csv = io::readTextFile(root + "/mav0/cam0/data.csv");
  ASSERT_TRUE(csv.isOk()) << csv.status().toString();
  Trajectory cam;
  std::vector<std::string_view> fields;
  for (const io::TextLine& line : csv->data) {
    io::splitFields(line.text, &fields);
    std::int64_t t_ns = 0;
    ASSERT_TRUE(!fields.empty() && io::parseInt64(fields[0], &t_ns)) << "data.csv:" << line.number;
    cam.push_back({t_ns, SE3()});
  }
  ASSERT_EQ(cam.size(), 95u);
  Result<Trajectory> gt = io::readEurocCsv(root + "/groundtruth/V1_01_easy.csv");
  ASSERT_TRUE(gt.isOk()) << gt.status().toString();

  AssociationOptions tol;
  tol.max_dt_ns = 1000;
  Result<Association> a = associate(cam, *gt, tol);
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  EXPECT_EQ(a->pairs.size(), 95u);
  EXPECT_LE(a->max_abs_dt_ns, 256);
  int off = 0;
  for (const MatchedPair& p : a->pairs) {
    EXPECT_EQ(p.gt_index, p.est_index);  // the ground truth starts at the first camera frame
    off += p.dt_ns != 0 ? 1 : 0;
  }
  EXPECT_EQ(off, 18);

  tol.max_dt_ns = 0;  // exact stamps only
  Result<Association> exact = associate(cam, *gt, tol);
  ASSERT_TRUE(exact.isOk()) << exact.status().toString();
  EXPECT_EQ(exact->pairs.size(), 95u - 18u);
}

TEST(EvalData, EurocTumCopyMatchesCsv) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  // The TUM copy has stamps rounded to 10 us and positions to 1 um: with a tolerance of 10 us
  // every pose matches and, unaligned, the two agree to rounding.
  const std::string root = dataPath("euroc_v1_01_easy_micro/groundtruth");
  Result<Trajectory> tum = io::readTum(root + "/V1_01_easy.txt");
  Result<Trajectory> csv = io::readEurocCsv(root + "/V1_01_easy.csv");
  ASSERT_TRUE(tum.isOk()) << tum.status().toString();
  ASSERT_TRUE(csv.isOk()) << csv.status().toString();
  EvalOptions opt;
  opt.association.max_dt_ns = 10'000;
  opt.alignment.mode = AlignMode::kNone;
  Result<Metrics> m = evaluate(*tum, *csv, opt);
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  EXPECT_EQ(m->matched, 2895);
  EXPECT_LE(m->max_abs_dt_ns, 5'000 + 256);
  EXPECT_LT(m->ate_position_m.max, 2e-6);
  EXPECT_LT(m->ate_rotation_deg.max, 1e-3);
}

}  // namespace
}  // namespace flyvo::eval
