#pragma once
// A rigid transform T_a_b (maps points in frame b into frame a) with the SE(3) exponential
// and logarithm. Debian 12 has no Sophus package, so this is the small subset flyvo needs.
// Tangent vectors are ordered (translation, rotation): xi = [v; w].

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace flyvo {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Skew-symmetric matrix: hat(a) * b == a.cross(b).
inline Eigen::Matrix3d hat(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

// Rotation exponential (Rodrigues) with a Taylor expansion near zero.
inline Eigen::Quaterniond expSO3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  if (theta < 1e-10) {
    Eigen::Quaterniond q(1.0, 0.5 * w.x(), 0.5 * w.y(), 0.5 * w.z());
    return q.normalized();
  }
  return Eigen::Quaterniond(Eigen::AngleAxisd(theta, w / theta));
}

inline Eigen::Vector3d logSO3(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest rotation
  const double sin_half = q.vec().norm();
  if (sin_half < 1e-10) return 2.0 * q.vec() / q.w();
  const double theta = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() * (theta / sin_half);
}

class SE3 {
 public:
  SE3() : q_(Eigen::Quaterniond::Identity()), t_(Eigen::Vector3d::Zero()) {}
  SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : q_(q.normalized()), t_(t) {}
  SE3(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : q_(Eigen::Quaterniond(R).normalized()), t_(t) {}
  explicit SE3(const Eigen::Matrix4d& T)
      : q_(Eigen::Quaterniond(Eigen::Matrix3d(T.topLeftCorner<3, 3>())).normalized()), t_(T.topRightCorner<3, 1>()) {}

  const Eigen::Quaterniond& unitQuaternion() const { return q_; }
  Eigen::Matrix3d rotationMatrix() const { return q_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Vector3d& translation() { return t_; }
  void setRotation(const Eigen::Quaterniond& q) { q_ = q.normalized(); }

  Eigen::Matrix4d matrix() const {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.topLeftCorner<3, 3>() = rotationMatrix();
    T.topRightCorner<3, 1>() = t_;
    return T;
  }

  SE3 inverse() const {
    const Eigen::Quaterniond qi = q_.conjugate();
    return SE3(qi, -(qi * t_));
  }
  SE3 operator*(const SE3& other) const { return SE3(q_ * other.q_, t_ + q_ * other.t_); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return q_ * p + t_; }

  // exp([v; w]) with the left Jacobian of SO(3) applied to v.
  static SE3 exp(const Vector6d& xi) {
    const Eigen::Vector3d v = xi.head<3>();
    const Eigen::Vector3d w = xi.tail<3>();
    const double theta = w.norm();
    const Eigen::Matrix3d W = hat(w);
    Eigen::Matrix3d V;
    if (theta < 1e-8) {
      V = Eigen::Matrix3d::Identity() + 0.5 * W + (1.0 / 6.0) * W * W;
    } else {
      const double t2 = theta * theta;
      V = Eigen::Matrix3d::Identity() + ((1.0 - std::cos(theta)) / t2) * W +
          ((theta - std::sin(theta)) / (t2 * theta)) * W * W;
    }
    return SE3(expSO3(w), V * v);
  }

  Vector6d log() const {
    const Eigen::Vector3d w = logSO3(q_);
    const double theta = w.norm();
    const Eigen::Matrix3d W = hat(w);
    Eigen::Matrix3d V_inv;
    if (theta < 1e-8) {
      V_inv = Eigen::Matrix3d::Identity() - 0.5 * W + (1.0 / 12.0) * W * W;
    } else {
      const double half = 0.5 * theta;
      V_inv = Eigen::Matrix3d::Identity() - 0.5 * W +
              (1.0 - half * std::cos(half) / std::sin(half)) / (theta * theta) * W * W;
    }
    Vector6d xi;
    xi.head<3>() = V_inv * t_;
    xi.tail<3>() = w;
    return xi;
  }

 private:
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
};

}  // namespace flyvo
