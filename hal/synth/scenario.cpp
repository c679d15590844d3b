// Scenario trajectories: closed-form, smooth functions of time, so the ground truth is exact
// at any instant (sub-frame poses for motion blur included).

#include <array>
#include <cmath>

#include "flyvo/synth/synth.h"
#include "rover.h"

namespace flyvo::synth {

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Quaterniond yawPitchRoll(double yaw, double pitch, double roll) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
}

// C2 step from 0 to 1 over s in [0, 1].
double smootherStep(double s) {
  if (s <= 0.0) return 0.0;
  if (s >= 1.0) return 1.0;
  return s * s * s * (s * (s * 6.0 - 15.0) + 10.0);
}

// Survey: legs along x of kLegM, lanes kLaneM apart; lanes go 0,1,2,3,2,1,0,... so the
// pattern stays inside the terrain tile however long the flight.
constexpr double kLegM = 30.0;
constexpr double kLaneM = 8.0;
constexpr double kLegS = 16.0;
constexpr double kTurnSharpness = 0.95;   // < 1; closer to 1 = straighter legs, tighter turns
constexpr double kLaneChangeHalf = 0.15;  // lane change spans +-0.15 leg around each turn

int laneOf(long long leg) {
  const long long p = leg % 6;
  return static_cast<int>(p <= 3 ? p : 6 - p);
}

SE3 surveyPose(double t) {
  const double u = t / kLegS;
  // Smoothed triangle wave: -1 at even turns, +1 at odd ones, nearly linear in between.
  const double x = 0.5 * kLegM * std::asin(kTurnSharpness * std::sin(kPi * (u - 0.5))) / std::asin(kTurnSharpness);
  const long long k = std::llround(u);
  double lane = 0.0;
  if (k >= 1) {
    const double s = smootherStep((u - static_cast<double>(k) + kLaneChangeHalf) / (2.0 * kLaneChangeHalf));
    lane = laneOf(k - 1) + (laneOf(k) - laneOf(k - 1)) * s;
  }
  const double y = -1.5 * kLaneM + kLaneM * lane;
  const double z = 7.5 + 0.3 * std::sin(2.0 * kPi * t / 23.0);
  const double yaw = 0.08 * std::sin(0.11 * t);
  const double pitch = 0.03 * std::sin(0.9 * t + 0.5);
  const double roll = 0.03 * std::sin(1.3 * t);
  return SE3(yawPitchRoll(yaw, pitch, roll), Eigen::Vector3d(x, y, z));
}

SE3 hoverPose(double t) {
  const Eigen::Vector3d p(2.0 + 0.25 * std::sin(0.5 * t), -3.0 + 0.2 * std::sin(0.37 * t + 1.0),
                          6.0 + 0.15 * std::sin(0.29 * t));
  return SE3(yawPitchRoll(0.3 * std::sin(0.2 * t), 0.03 * std::sin(0.7 * t), 0.03 * std::sin(0.53 * t + 2.0)), p);
}

SE3 aggressivePose(double t) {
  const Eigen::Vector3d p(6.0 * std::sin(0.5 * t) + 2.0 * std::sin(1.3 * t),
                          5.0 * std::sin(0.37 * t + 1.0) + 1.5 * std::sin(1.7 * t), 6.5 + 1.0 * std::sin(0.8 * t));
  const double yaw = 1.5 * std::sin(0.6 * t) + 0.5 * std::sin(1.9 * t);
  const double pitch = 0.3 * std::sin(1.4 * t + 0.7);
  const double roll = 0.35 * std::sin(1.1 * t);
  return SE3(yawPitchRoll(yaw, pitch, roll), p);
}

SE3 revisitPose(double t) {
  // Out 24 m and back on a loop: the camera leaves the start area completely (its footprint
  // is ~12 m wide) and returns over it every 30 s.
  const double th = 2.0 * kPi * t / 30.0;
  const Eigen::Vector3d p(-12.0 + 12.0 * (1.0 - std::cos(th)), 5.0 * std::sin(th), 7.0 + 0.3 * std::sin(0.4 * t));
  return SE3(yawPitchRoll(0.1 * std::sin(0.2 * t), 0.03 * std::sin(0.8 * t), 0.03 * std::sin(1.1 * t + 1.0)), p);
}

// Loop: a three-petal rose (r = kLoopRadiusM cos 3 theta) drawn once every kLoopRoseS, so every
// petal is flown again each rose and the centre is crossed three times per rose, each time on
// another heading. The body heads along the path, with a yaw swing on top (fast turns); the
// height rises and falls on a period the rose's does not share, so a place comes back at
// another height. Its terrain is scenarioTerrain()'s.
constexpr double kLoopRoseS = 60.0;
constexpr double kLoopRadiusM = 25.0;

SE3 loopPose(double t) {
  const double th = kPi * t / kLoopRoseS;
  const double r = kLoopRadiusM * std::cos(3.0 * th);
  const double dr = -3.0 * kLoopRadiusM * std::sin(3.0 * th);  // dr / dtheta, never 0 with r
  const Eigen::Vector3d p(r * std::cos(th), r * std::sin(th),
                          10.0 + 2.0 * std::sin(2.0 * kPi * t / 37.0) + 0.5 * std::sin(2.0 * kPi * t / 11.0));
  const double heading = std::atan2(dr * std::sin(th) + r * std::cos(th), dr * std::cos(th) - r * std::sin(th));
  const double yaw = heading + 0.5 * std::sin(2.0 * kPi * t / 8.0);
  const double pitch = 0.04 * std::sin(0.9 * t + 0.3);
  const double roll = 0.08 * std::sin(2.0 * kPi * t / 8.0 + 1.0);
  return SE3(yawPitchRoll(yaw, pitch, roll), p);
}

// Orbit: the camera circles a ground point and looks at it.
SE3 orbitCameraPose(double t) {
  const double th = 2.0 * kPi * t / 40.0;
  const Eigen::Vector3d p(4.0 * std::cos(th), 4.0 * std::sin(th), 8.0 + 0.2 * std::sin(0.3 * t));
  const Eigen::Vector3d target(0.0, 0.0, 0.0);
  const Eigen::Vector3d z_c = (target - p).normalized();
  const Eigen::Vector3d x_c = Eigen::Vector3d::UnitZ().cross(z_c).normalized();
  const Eigen::Vector3d y_c = z_c.cross(x_c);
  Eigen::Matrix3d R;
  R.col(0) = x_c;
  R.col(1) = y_c;
  R.col(2) = z_c;
  return SE3(R, p);
}

constexpr std::array<const char*, 8> kNames = {"hover",   "survey", "orbit",      "aggressive",
                                               "revisit", "rover",  "rover_team", "loop"};

}  // namespace

const char* scenarioName(ScenarioKind kind) { return kNames[static_cast<std::size_t>(kind)]; }

Result<ScenarioKind> parseScenario(std::string_view name) {
  for (std::size_t i = 0; i < kNames.size(); ++i) {
    if (name == kNames[i]) return static_cast<ScenarioKind>(i);
  }
  return Status(Errc::kInvalid,
                "unknown scenario '" + std::string(name) +
                    "' (expected hover, survey, orbit, aggressive, revisit, rover, rover_team or loop)");
}

double defaultDurationS(ScenarioKind kind) {
  switch (kind) {
    case ScenarioKind::kSurvey: return 4.0 * kLegS;  // four legs: 64 s
    case ScenarioKind::kOrbit: return 40.0;          // one full circle
    case ScenarioKind::kRevisit: return 60.0;        // two returns to the start
    case ScenarioKind::kRover:
    case ScenarioKind::kRoverTeam: return detail::roverDurationS();  // two laps
    case ScenarioKind::kLoop: return 200.0;                          // three roses and a third
    case ScenarioKind::kHover:
    case ScenarioKind::kAggressive: return 30.0;
  }
  return 30.0;
}

TerrainConfig scenarioTerrain(ScenarioKind kind, TerrainConfig base) {
  if (kind != ScenarioKind::kLoop) return base;
  // Coarser texels (less texture at the flight's ground sample distance, and a 82 m tile that
  // holds the whole rose and its footprint, so no place is seen twice at two positions),
  // higher relief, fewer craters and rocks.
  base.texel_m = 0.02;
  base.relief_m = 4.0;
  base.crater_density = 0.4;
  base.rock_density = 0.3;
  return base;
}

SE3 defaultT_flu_cam() {
  // Columns: camera x (image right) = body -y, camera y (image down) = body -x, optical axis
  // = body -z.
  Eigen::Matrix3d R_b_c;
  R_b_c << 0.0, -1.0, 0.0,  //
      -1.0, 0.0, 0.0,       //
      0.0, 0.0, -1.0;
  return SE3(R_b_c, Eigen::Vector3d(0.03, 0.0, -0.05));
}

Scenario::Scenario(ScenarioKind kind, SE3 T_flu_cam, int robot)
    : kind_(kind), T_flu_cam_(std::move(T_flu_cam)), robot_(robot) {}

SE3 Scenario::T_w_b(double t) const {
  switch (kind_) {
    case ScenarioKind::kHover: return hoverPose(t);
    case ScenarioKind::kSurvey: return surveyPose(t);
    case ScenarioKind::kOrbit: return orbitCameraPose(t) * T_flu_cam_.inverse();
    case ScenarioKind::kAggressive: return aggressivePose(t);
    case ScenarioKind::kRevisit: return revisitPose(t);
    case ScenarioKind::kRover: return detail::roverPose(t, 0);
    case ScenarioKind::kRoverTeam: return detail::roverPose(t, robot_);
    case ScenarioKind::kLoop: return loopPose(t);
  }
  return SE3();
}

Eigen::Vector3d Scenario::v_w(double t) const {
  constexpr double h = 1e-3;
  return (T_w_b(t + h).translation() - T_w_b(t - h).translation()) / (2.0 * h);
}

}  // namespace flyvo::synth
