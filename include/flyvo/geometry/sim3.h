#pragma once
// A similarity S_a_b (maps points in frame b into frame a: p_a = s R p_b + t) with the Sim(3)
// exponential and logarithm. Monocular odometry drifts in scale, so a loop between two
// keyframes is a similarity, not a rigid transform. Tangent vectors extend SE3's ordering
// with the log-scale: xi = [v; w; sigma], s = exp(sigma).
//
// A camera pose moved by a similarity keeps its rotation's meaning and moves its centre:
// applyToPose(T_b_c) is the rigid pose of camera c in frame a (the scale changes where the
// camera is, not how it is turned).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "flyvo/geometry/se3.h"

namespace flyvo {

using Vector7d = Eigen::Matrix<double, 7, 1>;
using Matrix7d = Eigen::Matrix<double, 7, 7>;

class Sim3 {
 public:
  Sim3() : q_(Eigen::Quaterniond::Identity()), t_(Eigen::Vector3d::Zero()) {}
  Sim3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t, double scale) : q_(q.normalized()), t_(t), s_(scale) {}
  // A rigid transform as a similarity of scale 1.
  explicit Sim3(const SE3& T) : q_(T.unitQuaternion()), t_(T.translation()) {}

  // From [s R, t; 0, 1], as Eigen::umeyama(src, dst, true) returns it (s > 0 assumed).
  static Sim3 fromMatrix(const Eigen::Matrix4d& S) {
    const Eigen::Matrix3d sR = S.topLeftCorner<3, 3>();
    const double s = std::cbrt(sR.determinant());
    return Sim3(Eigen::Quaterniond(Eigen::Matrix3d(sR / s)), S.topRightCorner<3, 1>(), s);
  }

  const Eigen::Quaterniond& unitQuaternion() const { return q_; }
  Eigen::Matrix3d rotationMatrix() const { return q_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return t_; }
  double scale() const { return s_; }

  // [s R, t; 0, 1]
  Eigen::Matrix4d matrix() const {
    Eigen::Matrix4d S = Eigen::Matrix4d::Identity();
    S.topLeftCorner<3, 3>() = s_ * rotationMatrix();
    S.topRightCorner<3, 1>() = t_;
    return S;
  }

  Sim3 inverse() const {
    const Eigen::Quaterniond qi = q_.conjugate();
    const double si = 1.0 / s_;
    return Sim3(qi, -si * (qi * t_), si);
  }
  Sim3 operator*(const Sim3& other) const { return Sim3(q_ * other.q_, t_ + s_ * (q_ * other.t_), s_ * other.s_); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return s_ * (q_ * p) + t_; }

  // The rigid part (rotation and translation), the scale dropped: the pose of a camera whose
  // similarity pose this is.
  SE3 toSE3() const { return SE3(q_, t_); }
  // (*this * Sim3(T_b_c)).toSE3(): camera c's rigid pose in frame a.
  SE3 applyToPose(const SE3& T_b_c) const { return SE3(q_ * T_b_c.unitQuaternion(), *this * T_b_c.translation()); }

  // Adj with exp(Adj xi) == S exp(xi) S^-1: moves a tangent vector from the right of S to its
  // left (and so a covariance across a composition).
  Matrix7d adjoint() const {
    const Eigen::Matrix3d R = rotationMatrix();
    Matrix7d A = Matrix7d::Zero();
    A.topLeftCorner<3, 3>() = s_ * R;
    A.block<3, 3>(0, 3) = hat(t_) * R;
    A.block<3, 1>(0, 6) = -t_;
    A.block<3, 3>(3, 3) = R;
    A(6, 6) = 1.0;
    return A;
  }

  static Sim3 exp(const Vector7d& xi) {
    const Eigen::Vector3d w = xi.segment<3>(3);
    const double sigma = xi[6];
    return Sim3(expSO3(w), leftJacobian(w, sigma) * xi.head<3>(), std::exp(sigma));
  }

  Vector7d log() const {
    const Eigen::Vector3d w = logSO3(q_);
    const double sigma = std::log(s_);
    Vector7d xi;
    xi.head<3>() = leftJacobian(w, sigma).inverse() * t_;
    xi.segment<3>(3) = w;
    xi[6] = sigma;
    return xi;
  }

  // The matrix W with exp([v; w; sigma]).translation() == W v: the integral of
  // exp(u (sigma + hat(w))) over u in [0, 1], written as a I + b hat(w) + c hat(w)^2.
  static Eigen::Matrix3d leftJacobian(const Eigen::Vector3d& w, double sigma) {
    constexpr double kSmall = 1e-7;
    const double theta = w.norm();
    const double theta2 = theta * theta;
    const Eigen::Matrix3d W = hat(w);
    double a, b, c;
    if (std::abs(sigma) < kSmall) {
      a = 1.0;
      if (theta < kSmall) {
        b = 0.5;
        c = 1.0 / 6.0;
      } else {
        b = (1.0 - std::cos(theta)) / theta2;
        c = (theta - std::sin(theta)) / (theta2 * theta);
      }
    } else {
      const double es = std::exp(sigma);
      a = (es - 1.0) / sigma;
      const double sigma2 = sigma * sigma;
      if (theta < kSmall) {
        b = ((sigma - 1.0) * es + 1.0) / sigma2;
        c = (es * (0.5 * sigma2 - sigma + 1.0) - 1.0) / (sigma2 * sigma);
      } else {
        const double es_sin = es * std::sin(theta);
        const double es_cos = es * std::cos(theta);
        const double d = theta2 + sigma2;
        b = (es_sin * sigma + (1.0 - es_cos) * theta) / (theta * d);
        c = (a - ((es_cos - 1.0) * sigma + es_sin * theta) / d) / theta2;
      }
    }
    return a * Eigen::Matrix3d::Identity() + b * W + c * W * W;
  }

 private:
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
  double s_ = 1.0;
};

}  // namespace flyvo
