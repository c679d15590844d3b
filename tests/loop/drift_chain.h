#pragma once
// A synthetic keyframe flight for the pose graph: laps of a wavy circle whose odometry drifts in
// scale and yaw, and loops between laps measured from the ground truth in the odometry's own
// local scales (what a Sim(3) verification between the two keyframes would find). Shared by
// the pose graph's tests and its benchmark, so both solve the same problem.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "flyvo/core/frame_id.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/sim3.h"

namespace flyvo::testsupport {

struct DriftChainSpec {
  int keyframes = 400;
  int laps = 4;
  double radius_m = 20.0;
  double scale_drift = 0.3;          // the odometry's units per metre fall by exp(-this) over the flight
  double yaw_drift_deg = 0.05;       // per keyframe
  double noise_translation = 0.002;  // relative, per edge
  double noise_rotation_deg = 0.02;  // per edge
  std::uint32_t seed = 1;
};

struct ChainLoop {
  int a = 0;  // older keyframe index
  int b = 0;
  Sim3 S_a_b;  // b's camera frame into a's, in each one's odometry units
};

struct DriftChain {
  std::vector<SE3> T_w_c;     // ground truth
  std::vector<double> units;  // the odometry's units per metre at each keyframe
  std::vector<SE3> T_odom_c;  // the drifting odometry

  int size() const { return static_cast<int>(T_w_c.size()); }

  // The true similarity between keyframes a and b as a Sim(3) verification would measure it.
  Sim3 trueLoop(int a, int b) const {
    const auto S = [&](int k) { return Sim3(T_w_c[k].unitQuaternion(), T_w_c[k].translation(), 1.0 / units[k]); };
    return S(a).inverse() * S(b);
  }
  // The keyframe of lap 0 nearest to keyframe b, among those `held` accepts.
  template <class Held>
  int nearestInFirstLap(int b, int laps, Held&& held) const {
    const int per_lap = size() / laps;
    int best = -1;
    for (int a = 0; a < per_lap; ++a) {
      if (!held(a)) continue;
      const double d = (T_w_c[a].translation() - T_w_c[b].translation()).norm();
      if (best < 0 || d < (T_w_c[best].translation() - T_w_c[b].translation()).norm()) best = a;
    }
    return best;
  }
};

inline DriftChain makeDriftChain(const DriftChainSpec& spec) {
  DriftChain c;
  std::mt19937 rng(spec.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double deg = std::numbers::pi / 180.0;
  for (int k = 0; k < spec.keyframes; ++k) {
    const double phase = 2.0 * std::numbers::pi * spec.laps * k / spec.keyframes;
    // A circle at 30 m, with the height and the radius wavering so the laps are not planar.
    const double r = spec.radius_m * (1.0 + 0.1 * std::sin(3.0 * phase));
    const Eigen::Vector3d p(r * std::cos(phase), r * std::sin(phase), 30.0 + 2.0 * std::sin(2.0 * phase));
    // Looking down (camera z towards -z of the world), the camera's x along the flight.
    const Eigen::Matrix3d R_down = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(phase + 0.5 * std::numbers::pi, Eigen::Vector3d::UnitZ()) * R_down;
    c.T_w_c.emplace_back(R, p);
    c.units.push_back(std::exp(-spec.scale_drift * k / std::max(1, spec.keyframes - 1)));
  }
  c.T_odom_c.push_back(c.T_w_c[0]);
  for (int k = 1; k < spec.keyframes; ++k) {
    const SE3 T_true = c.T_w_c[k - 1].inverse() * c.T_w_c[k];
    const double step = T_true.translation().norm();
    Eigen::Vector3d t = c.units[k] * T_true.translation();
    for (int i = 0; i < 3; ++i) t[i] += spec.noise_translation * step * n01(rng);
    Eigen::Vector3d w(n01(rng), n01(rng), n01(rng));
    w *= spec.noise_rotation_deg * deg;
    w.z() += spec.yaw_drift_deg * deg;  // about the camera's optical axis: world yaw when looking down
    const SE3 T_step(T_true.unitQuaternion() * expSO3(w), t);
    c.T_odom_c.push_back(c.T_odom_c.back() * T_step);
  }
  return c;
}

// Feeds the chain's keyframes to a pose graph (flyvo::loop::PoseGraph; a template so that this
// header needs only geometry), closing `loops_per_lap` loops in every lap after the first, each
// to the nearest keyframe of the first lap the graph still holds. Keyframe k is FrameId(id(k)).
// False at the first refusal.
template <class Graph, class IdOf>
bool feedChain(Graph& graph, const DriftChain& chain, int laps, int loops_per_lap, const Matrix7d& information,
               IdOf&& id) {
  const int per_lap = chain.size() / laps;
  const int every = std::max(1, per_lap / loops_per_lap);
  for (int k = 0; k < chain.size(); ++k) {
    if (!graph.addKeyframe(id(k), k, chain.T_odom_c[k])) return false;
    if (k < per_lap || (k % per_lap) % every != every / 2 || (k % per_lap) / every >= loops_per_lap) continue;
    const int a = chain.nearestInFirstLap(k, laps, [&](int i) { return graph.contains(id(i)); });
    if (a < 0 || !graph.addLoop(id(a), id(k), chain.trueLoop(a, k), information)) return false;
  }
  return true;
}

// RMS position error after the best Sim(3) alignment (Umeyama), as flyvo-eval reports ATE.
inline double sim3Ate(const std::vector<Eigen::Vector3d>& estimate, const std::vector<Eigen::Vector3d>& truth) {
  Eigen::Matrix3Xd E(3, static_cast<Eigen::Index>(estimate.size()));
  Eigen::Matrix3Xd G(3, static_cast<Eigen::Index>(truth.size()));
  for (std::size_t i = 0; i < estimate.size(); ++i) {
    E.col(static_cast<Eigen::Index>(i)) = estimate[i];
    G.col(static_cast<Eigen::Index>(i)) = truth[i];
  }
  const Eigen::Matrix4d T = Eigen::umeyama(E, G, true);
  const Eigen::Matrix3Xd aligned = (T.topLeftCorner<3, 3>() * E).colwise() + T.topRightCorner<3, 1>();
  return std::sqrt((aligned - G).colwise().squaredNorm().mean());
}

}  // namespace flyvo::testsupport
