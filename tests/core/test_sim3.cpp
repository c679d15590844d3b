#include <gtest/gtest.h>

#include <random>

#include "flyvo/geometry/sim3.h"

namespace flyvo {
namespace {

Vector7d randomTangent(std::mt19937& rng, double scale) {
  std::normal_distribution<double> n(0.0, scale);
  Vector7d xi;
  for (int i = 0; i < 7; ++i) xi[i] = n(rng);
  return xi;
}

// exp of the 4x4 Lie-algebra matrix [hat(w) + sigma I, v; 0, 0] by a long Taylor series.
Eigen::Matrix4d seriesExp(const Vector7d& xi) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = hat(xi.segment<3>(3)) + xi[6] * Eigen::Matrix3d::Identity();
  X.topRightCorner<3, 1>() = xi.head<3>();
  Eigen::Matrix4d term = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d sum = Eigen::Matrix4d::Identity();
  for (int n = 1; n < 40; ++n) {
    term = term * X / n;
    sum += term;
  }
  return sum;
}

TEST(Sim3, ExpMatchesMatrixExponentialSeriesInEveryBranch) {
  // Each combination of small and large rotation and log-scale takes its own branch.
  for (double w : {0.0, 1e-9, 0.7}) {
    for (double sigma : {0.0, 1e-9, -0.4, 0.3}) {
      Vector7d xi;
      xi << 0.3, -0.2, 0.5, 0.4 * w, -0.7 * w, 0.2 * w, sigma;
      if (w > 0.5) xi.segment<3>(3) = Eigen::Vector3d(0.4, -0.7, 0.2);
      EXPECT_LT((Sim3::exp(xi).matrix() - seriesExp(xi)).norm(), 1e-9) << "w " << w << " sigma " << sigma;
    }
  }
}

TEST(Sim3, ExpLogRoundTrip) {
  std::mt19937 rng(11);
  for (double scale : {1e-9, 1e-4, 0.3, 1.0}) {
    for (int k = 0; k < 50; ++k) {
      const Vector7d xi = randomTangent(rng, scale);
      if (xi.segment<3>(3).norm() > 3.0) continue;  // log is unique only below pi
      const Vector7d back = Sim3::exp(xi).log();
      EXPECT_LT((back - xi).norm(), 1e-8 * std::max(1.0, xi.norm())) << "scale " << scale;
    }
  }
}

TEST(Sim3, CompositionInverseAndActionAgreeWithMatrices) {
  std::mt19937 rng(5);
  const Sim3 A = Sim3::exp(randomTangent(rng, 0.5));
  const Sim3 B = Sim3::exp(randomTangent(rng, 0.5));
  const Eigen::Vector3d p(1.0, -2.0, 3.0);
  EXPECT_LT(((A * B).matrix() - A.matrix() * B.matrix()).norm(), 1e-12);
  EXPECT_LT((A.inverse().matrix() - A.matrix().inverse()).norm(), 1e-12);
  EXPECT_LT(((A * B) * p - A * (B * p)).norm(), 1e-12);
  EXPECT_LT(((A * A.inverse()) * p - p).norm(), 1e-12);
  EXPECT_NEAR((A * B).scale(), A.scale() * B.scale(), 1e-12);
  const Eigen::Vector4d ph = A.matrix() * p.homogeneous();
  EXPECT_LT((A * p - ph.head<3>()).norm(), 1e-12);
}

TEST(Sim3, FromMatrixTakesUmeyamasResult) {
  std::mt19937 rng(4);
  const Sim3 S = Sim3::exp(randomTangent(rng, 0.7));
  Eigen::Matrix3Xd src(3, 6);
  for (int i = 0; i < 6; ++i) src.col(i) = Eigen::Vector3d(i, (i * i) % 5, 2.0 - i) * 0.7;
  Eigen::Matrix3Xd dst(3, 6);
  for (int i = 0; i < 6; ++i) dst.col(i) = S * Eigen::Vector3d(src.col(i));
  const Sim3 fitted = Sim3::fromMatrix(Eigen::umeyama(src, dst, true));
  EXPECT_LT((fitted.matrix() - S.matrix()).norm(), 1e-9);
  EXPECT_NEAR(fitted.scale(), S.scale(), 1e-12);
}

TEST(Sim3, AdjointMovesATangentAcross) {
  std::mt19937 rng(9);
  const Sim3 S = Sim3::exp(randomTangent(rng, 0.6));
  const Vector7d xi = randomTangent(rng, 0.2);
  const Eigen::Matrix4d lhs = Sim3::exp(S.adjoint() * xi).matrix();
  const Eigen::Matrix4d rhs = (S * Sim3::exp(xi) * S.inverse()).matrix();
  EXPECT_LT((lhs - rhs).norm(), 1e-9);
}

TEST(Sim3, RigidPosesConvertWithScaleOne) {
  std::mt19937 rng(2);
  Vector6d xi;
  for (int i = 0; i < 6; ++i) xi[i] = std::normal_distribution<double>(0.0, 0.5)(rng);
  const SE3 T = SE3::exp(xi);
  const Sim3 S(T);
  EXPECT_EQ(S.scale(), 1.0);
  EXPECT_LT((S.matrix() - T.matrix()).norm(), 1e-12);
  EXPECT_LT((S.toSE3().matrix() - T.matrix()).norm(), 1e-12);
}

TEST(Sim3, ApplyToPoseMovesTheCentreAndTurnsTheCamera) {
  const Sim3 S_a_b(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(1.0, 2.0, 3.0),
                   2.0);
  const SE3 T_b_c(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX())),
                  Eigen::Vector3d(0.5, 0.0, -1.0));
  const SE3 T_a_c = S_a_b.applyToPose(T_b_c);
  EXPECT_LT((T_a_c.translation() - S_a_b * T_b_c.translation()).norm(), 1e-12);
  EXPECT_LT((T_a_c.rotationMatrix() - S_a_b.rotationMatrix() * T_b_c.rotationMatrix()).norm(), 1e-12);
  EXPECT_LT((T_a_c.matrix() - (S_a_b * Sim3(T_b_c)).toSE3().matrix()).norm(), 1e-12);
}

}  // namespace
}  // namespace flyvo
