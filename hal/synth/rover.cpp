// The rover: a ground vehicle with a downward camera, driving laps of a rectangle whose legs
// exercise what a ground robot does: a continuous weave, stop-and-go, turns on the spot (one
// of them more than a full turn), a steady cruise. Every segment is closed form in time, so
// the ground truth is exact at any instant; segments join at rest or at equal velocity.
//
// The body origin rides on the ground (z near 0); the terrain under the wheels tilts it by a
// degree or so and lifts it by millimetres, as a function of where it is (a stopped rover
// keeps its attitude).

#include "rover.h"

#include <array>
#include <cmath>

#include "flyvo/synth/synth.h"

namespace flyvo::synth {

namespace detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

double smoothStep5(double s) {
  if (s <= 0.0) return 0.0;
  if (s >= 1.0) return 1.0;
  return s * s * s * (s * (s * 6.0 - 15.0) + 10.0);
}

// The integral of smoothStep5 from 0 to s (s in [0, 1]).
double smoothStep5Integral(double s) { return s * s * s * s * (s * (s - 3.0) + 2.5); }

// Fraction of a leg covered at s in [0, 1] when the speed ramps up over the first `ramp` of
// the time, cruises, and ramps down over the last `ramp` (C2 at both ends, at rest).
double cruiseProgress(double s, double ramp) {
  const double total = 1.0 - ramp;  // ramp * F(1) twice + the cruise
  if (s <= 0.0) return 0.0;
  if (s >= 1.0) return 1.0;
  double d = 0.0;
  if (s < ramp) {
    d = ramp * smoothStep5Integral(s / ramp);
  } else if (s <= 1.0 - ramp) {
    d = 0.5 * ramp + (s - ramp);
  } else {
    d = total - ramp * smoothStep5Integral((1.0 - s) / ramp);
  }
  return d / total;
}

enum class Seg { kPause, kWeave, kStraight, kCruise, kTurn };

struct Segment {
  Seg kind;
  double duration_s;
  double length_m;  // drive segments
  double yaw_rad;   // turns
};

constexpr double kDeg = kPi / 180.0;
constexpr double kWeaveAmplitudeM = 0.3;
constexpr int kWeaveHumps = 2;

// One lap, anticlockwise; the turns add up to two full turns, so a lap ends where it began.
constexpr std::array<Segment, 14> kLap = {{
    {Seg::kPause, 1.5, 0.0, 0.0},
    {Seg::kWeave, 12.0, 4.0, 0.0},  // +x, continuous
    {Seg::kTurn, 4.0, 0.0, 90.0 * kDeg},
    {Seg::kStraight, 3.5, 1.0, 0.0},  // +y, stop and go
    {Seg::kPause, 1.5, 0.0, 0.0},
    {Seg::kStraight, 3.5, 1.0, 0.0},
    {Seg::kPause, 1.5, 0.0, 0.0},
    {Seg::kStraight, 3.5, 1.0, 0.0},
    {Seg::kTurn, 12.0, 0.0, 450.0 * kDeg},  // on the spot, more than a full turn
    {Seg::kCruise, 10.0, 4.0, 0.0},         // -x, continuous
    {Seg::kTurn, 4.0, 0.0, 90.0 * kDeg},
    {Seg::kWeave, 9.0, 3.0, 0.0},  // -y
    {Seg::kTurn, 4.0, 0.0, 90.0 * kDeg},
    {Seg::kPause, 1.0, 0.0, 0.0},
}};

constexpr double lapDuration() {
  double t = 0.0;
  for (const Segment& s : kLap) t += s.duration_s;
  return t;
}
constexpr double kLapS = lapDuration();

struct Pose2 {
  double x = 0.0, y = 0.0, yaw = 0.0;
};

// Pose at fraction u of segment `s` that starts at `p0`.
Pose2 segmentPose(const Segment& s, const Pose2& p0, double u) {
  const double c = std::cos(p0.yaw), sn = std::sin(p0.yaw);
  double fwd = 0.0, side = 0.0, dyaw = 0.0;
  switch (s.kind) {
    case Seg::kPause: break;
    case Seg::kStraight: fwd = s.length_m * smoothStep5(u); break;
    case Seg::kCruise: fwd = s.length_m * cruiseProgress(u, 0.2); break;
    case Seg::kWeave: {
      fwd = s.length_m * cruiseProgress(u, 0.2);
      const double k = kPi * kWeaveHumps / s.length_m;
      const double sk = std::sin(k * fwd);
      side = kWeaveAmplitudeM * sk * sk;
      dyaw = std::atan(kWeaveAmplitudeM * k * std::sin(2.0 * k * fwd));
      break;
    }
    case Seg::kTurn: dyaw = s.yaw_rad * smoothStep5(u); break;
  }
  return Pose2{p0.x + c * fwd - sn * side, p0.y + sn * fwd + c * side, p0.yaw + dyaw};
}

Pose2 lapPose(double t) {
  const double laps = std::floor(t / kLapS);
  double tl = t - laps * kLapS;
  Pose2 p;
  p.yaw = laps * 4.0 * kPi;  // two full turns a lap
  for (const Segment& s : kLap) {
    if (tl < s.duration_s) return segmentPose(s, p, tl / s.duration_s);
    p = segmentPose(s, p, 1.0);
    // A weave ends level with its start; keep the lap exactly closed.
    if (s.kind == Seg::kWeave) p.yaw = std::round(p.yaw / (0.5 * kPi)) * 0.5 * kPi;
    tl -= s.duration_s;
  }
  return p;
}

}  // namespace

double roverDurationS() { return 2.0 * kLapS; }

SE3 roverPose(double t_s, int robot) {
  // The second rover drives the same lap half a lap later, from a start 2 m and 1.5 m away,
  // so the two cross each other's ground at other times.
  const double t = robot == 0 ? t_s : t_s + 0.5 * kLapS;
  const double ox = robot == 0 ? 0.0 : 2.0, oy = robot == 0 ? 0.0 : 1.5;
  const Pose2 p = lapPose(t);
  const double x = p.x + ox, y = p.y + oy;
  // Attitude and lift from the ground under the wheels, as functions of position.
  const double pitch = 0.012 * std::sin(2.3 * x + 1.1 * y) + 0.006 * std::sin(5.1 * y - 3.7 * x + 0.4);
  const double roll = 0.010 * std::sin(1.7 * y - 2.9 * x + 1.3) + 0.005 * std::sin(4.3 * x + 6.1 * y);
  const double z = 0.002 * std::sin(1.9 * x + 2.7 * y + 0.8);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(p.yaw, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
  return SE3(q, Eigen::Vector3d(x, y, z));
}

}  // namespace detail

bool isRover(ScenarioKind kind) { return kind == ScenarioKind::kRover || kind == ScenarioKind::kRoverTeam; }

SE3 roverT_flu_cam() {
  Eigen::Matrix3d R_b_c;    // as defaultT_flu_cam(): image right = body -y, image down = body -x
  R_b_c << 0.0, -1.0, 0.0,  //
      -1.0, 0.0, 0.0,       //
      0.0, 0.0, -1.0;
  return SE3(R_b_c, Eigen::Vector3d(0.25, 0.0, kRoverCameraHeightM));
}

SE3 defaultT_flu_cam(ScenarioKind kind) { return isRover(kind) ? roverT_flu_cam() : defaultT_flu_cam(); }

TerrainConfig roverTerrain(const TerrainConfig& base, bool deck) {
  TerrainConfig c;
  c.seed = base.seed;
  c.threads = base.threads;
  // 2 mm texels (the camera sees about 1 mm a pixel from 0.5 m): with the default 4096 a
  // side, an 8.2 m tile, larger than a lap with the camera's footprint.
  c.size_log2 = base.size_log2;
  c.texel_m = 0.002;
  c.height_step_log2 = 1;
  c.relief_m = 0.004;  // gentle undulation, millimetres over metres
  c.crater_density = 0.0;
  c.rock_density = deck ? 0.0 : 1.0;
  c.max_rock_radius_m = 0.06;  // pebbles and small stones, nothing the rover would climb
  c.albedo_contrast = deck ? 0.5 : 2.0;
  return c;
}

}  // namespace flyvo::synth
