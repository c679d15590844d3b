#include <gtest/gtest.h>

#include <random>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo {
namespace {

Vector6d randomTwist(std::mt19937& rng, double scale) {
  std::normal_distribution<double> n(0.0, scale);
  Vector6d xi;
  for (int i = 0; i < 6; ++i) xi[i] = n(rng);
  return xi;
}

TEST(Se3, ExpLogRoundTrip) {
  std::mt19937 rng(7);
  for (double scale : {1e-9, 1e-4, 0.3, 1.0}) {
    for (int k = 0; k < 50; ++k) {
      const Vector6d xi = randomTwist(rng, scale);
      if (xi.tail<3>().norm() > 3.0) continue;  // log is unique only below pi
      const Vector6d back = SE3::exp(xi).log();
      EXPECT_LT((back - xi).norm(), 1e-9 * std::max(1.0, xi.norm())) << "scale " << scale;
    }
  }
}

TEST(Se3, ExpMatchesMatrixExponentialSeries) {
  // exp of the 4x4 twist matrix by a long Taylor series is the reference.
  Vector6d xi;
  xi << 0.3, -0.2, 0.5, 0.4, -0.7, 0.2;
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = hat(xi.tail<3>());
  X.topRightCorner<3, 1>() = xi.head<3>();
  Eigen::Matrix4d term = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d sum = Eigen::Matrix4d::Identity();
  for (int n = 1; n < 30; ++n) {
    term = term * X / n;
    sum += term;
  }
  EXPECT_LT((SE3::exp(xi).matrix() - sum).norm(), 1e-12);
}

TEST(Se3, InverseAndComposition) {
  std::mt19937 rng(3);
  const SE3 A = SE3::exp(randomTwist(rng, 0.5));
  const SE3 B = SE3::exp(randomTwist(rng, 0.5));
  const Eigen::Vector3d p(1.0, -2.0, 3.0);
  EXPECT_LT(((A * B) * p - A * (B * p)).norm(), 1e-12);
  EXPECT_LT(((A.inverse() * A) * p - p).norm(), 1e-12);
  EXPECT_LT(((A * B).matrix() - A.matrix() * B.matrix()).norm(), 1e-12);
}

TEST(Status, CarriesCodeAndMessage) {
  const Status ok = Status::ok();
  EXPECT_TRUE(ok.isOk());
  const Status bad(Errc::kCorrupt, "data.csv:12: expected 2 columns");
  EXPECT_FALSE(bad.isOk());
  EXPECT_EQ(bad.toString(), "corrupt: data.csv:12: expected 2 columns");
  Result<int> r = bad;
  EXPECT_FALSE(r.isOk());
  EXPECT_EQ(r.status().code(), Errc::kCorrupt);
  Result<int> v = 4;
  ASSERT_TRUE(v.isOk());
  EXPECT_EQ(*v, 4);
}

}  // namespace
}  // namespace flyvo
