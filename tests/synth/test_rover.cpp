// The rover scenarios: a downward camera at a rover's height, the motions a ground robot
// makes (stop-and-go, turns on the spot), and rover_team's two sequences.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "flyvo/synth/synth.h"
#include "temp_dir.h"

namespace flyvo::synth {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

double yawOf(const SE3& T_w_b) {
  const Eigen::Vector3d x = T_w_b.rotationMatrix().col(0);
  return std::atan2(x.y(), x.x());
}

TEST(RoverScenario, NamesDurationAndMount) {
  for (const char* name : {"rover", "rover_team"}) {
    auto k = parseScenario(name);
    ASSERT_TRUE(k.isOk()) << name;
    EXPECT_STREQ(scenarioName(*k), name);
    EXPECT_TRUE(isRover(*k));
    EXPECT_GE(defaultDurationS(*k), 120.0);
  }
  EXPECT_FALSE(isRover(ScenarioKind::kSurvey));
  EXPECT_NE(parseScenario("rovr").status().message().find("rover_team"), std::string::npos);
  EXPECT_NEAR(defaultT_flu_cam(ScenarioKind::kRover).translation().z(), kRoverCameraHeightM, 0.0);
  EXPECT_EQ(defaultT_flu_cam(ScenarioKind::kSurvey).translation(), defaultT_flu_cam().translation());
}

// Over the whole flight: the camera 0.2-0.8 m over the ground and looking down within a few
// degrees; standstills and turns on the spot happen; the motion is smooth.
TEST(RoverScenario, AGroundRobotsMotion) {
  TerrainConfig base;
  base.size_log2 = 10;
  auto terrain = Terrain::generate(roverTerrain(base, false));
  ASSERT_TRUE(terrain.isOk());
  const Scenario rover(ScenarioKind::kRover);
  constexpr double dt = 0.02;
  double still_s = 0.0, longest_still_s = 0.0, max_spin = 0.0, max_tilt = 0.0;
  int standstills = 0;
  bool spun_in_place = false;
  SE3 prev = rover.T_w_b(0.0);
  for (double t = dt; t <= defaultDurationS(ScenarioKind::kRover); t += dt) {
    const SE3 T_w_b = rover.T_w_b(t);
    const SE3 T_w_c = rover.T_w_c(t);
    const Eigen::Vector3d c = T_w_c.translation();
    const double clearance = c.z() - (*terrain)->heightAt(c.x(), c.y());
    ASSERT_GT(clearance, 0.2) << "t=" << t;
    ASSERT_LT(clearance, 0.8) << "t=" << t;
    const Eigen::Vector3d axis = T_w_c.rotationMatrix().col(2);
    max_tilt = std::max(max_tilt, std::acos(-axis.z()));
    const double speed = (T_w_b.translation() - prev.translation()).norm() / dt;
    double dyaw = yawOf(T_w_b) - yawOf(prev);
    dyaw = std::remainder(dyaw, 2.0 * kPi);
    const double spin = std::abs(dyaw) / dt;
    max_spin = std::max(max_spin, spin);
    if (spin > 0.5 && speed < 1e-3) spun_in_place = true;
    if (speed < 1e-6 && spin < 1e-6) {
      still_s += dt;
    } else {
      if (still_s >= 1.0) ++standstills;
      longest_still_s = std::max(longest_still_s, still_s);
      still_s = 0.0;
    }
    prev = T_w_b;
  }
  EXPECT_LT(max_tilt, 3.0 * kPi / 180.0);
  EXPECT_GE(standstills, 4);  // stop-and-go twice a lap, and the lap's end
  EXPECT_TRUE(spun_in_place);
  EXPECT_LT(max_spin, 2.0);  // rad/s
}

TEST(RoverScenario, TeamWritesTwoRoversOnTheSameGround) {
  const fs::path out = testsupport::scratchPath("rover_team");
  SequenceConfig c;
  c.scenario = ScenarioKind::kRoverTeam;
  c.duration_s = 0.05;
  c.terrain.size_log2 = 9;
  auto stats = writeSequence(c, out.string());
  ASSERT_TRUE(stats.isOk()) << stats.status().toString();
  EXPECT_EQ(stats->frames_written, 2 * 3);
  for (const char* r : {"rover0", "rover1"}) {
    EXPECT_TRUE(fs::exists(out / r / "mav0" / "cam0" / "data.csv")) << r;
    EXPECT_TRUE(fs::exists(out / r / "mav0" / "state_groundtruth_estimate0" / "data.csv")) << r;
  }
  const Scenario a(ScenarioKind::kRoverTeam, roverT_flu_cam(), 0), b(ScenarioKind::kRoverTeam, roverT_flu_cam(), 1);
  EXPECT_GT((a.T_w_b(0.0).translation() - b.T_w_b(0.0).translation()).norm(), 0.5);
  fs::remove_all(out);
}

TEST(RoverScenario, DeckIsDullerThanSoilAndOnlyForRovers) {
  TerrainConfig base;
  base.size_log2 = 9;
  auto soil = Terrain::generate(roverTerrain(base, false));
  auto deck = Terrain::generate(roverTerrain(base, true));
  ASSERT_TRUE(soil.isOk() && deck.isOk());
  const auto spread = [](const Terrain& t) {
    double s = 0.0, s2 = 0.0;
    int n = 0;
    for (double x = 0.0; x < 1.0; x += 0.003) {
      const double v = t.radianceAt(x, 0.37, 0.0f);
      s += v;
      s2 += v * v;
      ++n;
    }
    return std::sqrt(s2 / n - (s / n) * (s / n));
  };
  EXPECT_LT(spread(**deck), 0.5 * spread(**soil));
  SequenceConfig c;
  c.deck = true;
  EXPECT_FALSE(c.validate().isOk());
  c.scenario = ScenarioKind::kRover;
  EXPECT_TRUE(c.validate().isOk());
}

}  // namespace
}  // namespace flyvo::synth
