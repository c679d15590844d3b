// Scenarios, frame plans, EuRoC sequence output and the flyvo-synth CLI.

#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "binary_command.h"
#include "flyvo/synth/synth.h"
#include "temp_dir.h"

namespace flyvo::synth {
namespace {

namespace fs = std::filesystem;
using testsupport::readFile;
using testsupport::scratchPath;

constexpr double kPi = 3.14159265358979323846;
constexpr ScenarioKind kAll[] = {ScenarioKind::kHover,      ScenarioKind::kSurvey,  ScenarioKind::kOrbit,
                                 ScenarioKind::kAggressive, ScenarioKind::kRevisit, ScenarioKind::kLoop};

std::vector<std::string> dataLines(const fs::path& csv) {
  std::ifstream in(csv);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line[0] != '#') lines.push_back(line);
  }
  return lines;
}

// Every regular file under root, relative path -> contents.
std::vector<std::pair<std::string, std::string>> snapshot(const fs::path& root) {
  std::vector<std::pair<std::string, std::string>> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files.emplace_back(fs::relative(e.path(), root).string(), readFile(e.path()));
  }
  std::sort(files.begin(), files.end());
  return files;
}

SequenceConfig shortConfig(ScenarioKind k, double duration_s) {
  SequenceConfig c;
  c.scenario = k;
  c.duration_s = duration_s;
  c.terrain.size_log2 = 10;  // 10 m tile: fast to generate, it wraps under the flight
  return c;
}

TEST(SynthScenario, SurveyIsAtLeastSixtySecondsAtFiveToTenMetres) {
  EXPECT_GE(defaultDurationS(ScenarioKind::kSurvey), 60.0);
  TerrainConfig tc;  // the default terrain the CLI renders
  for (std::uint64_t seed : {1u, 2u}) {
    tc.seed = seed;
    auto terrain = Terrain::generate(tc);
    ASSERT_TRUE(terrain);
    const Scenario sc(ScenarioKind::kSurvey);
    double lo = 1e9, hi = -1e9, path = 0.0;
    Eigen::Vector3d prev = sc.T_w_c(0.0).translation();
    for (double t = 0.0; t <= defaultDurationS(ScenarioKind::kSurvey); t += 0.05) {
      const Eigen::Vector3d p = sc.T_w_c(t).translation();
      const double agl = p.z() - (*terrain)->heightAt(p.x(), p.y());
      lo = std::min(lo, agl);
      hi = std::max(hi, agl);
      path += (p - prev).norm();
      prev = p;
    }
    EXPECT_GE(lo, 5.0) << "seed " << seed;
    EXPECT_LE(hi, 10.0) << "seed " << seed;
    EXPECT_GT(path, 100.0);  // it actually surveys
  }
}

TEST(SynthScenario, AllStayClearOfTheGroundAndLookDown) {
  auto default_terrain = Terrain::generate(TerrainConfig{});
  auto loop_terrain = Terrain::generate(scenarioTerrain(ScenarioKind::kLoop, TerrainConfig{}));
  ASSERT_TRUE(default_terrain);
  ASSERT_TRUE(loop_terrain);
  for (ScenarioKind k : kAll) {
    const auto& terrain = k == ScenarioKind::kLoop ? loop_terrain : default_terrain;
    const Scenario sc(k);
    for (double t = 0.0; t <= 2.0 * defaultDurationS(k); t += 0.1) {
      const SE3 T = sc.T_w_c(t);
      const Eigen::Vector3d p = T.translation();
      ASSERT_GT(p.z() - (*terrain)->heightAt(p.x(), p.y()), 2.5) << scenarioName(k) << " t=" << t;
      const Eigen::Vector3d axis = T.rotationMatrix().col(2);
      // Optical axis within 60 degrees of straight down.
      ASSERT_LT(axis.z(), -0.5) << scenarioName(k) << " t=" << t;
    }
  }
}

TEST(SynthScenario, MotionIsSmooth) {
  for (ScenarioKind k : kAll) {
    const Scenario sc(k);
    double max_acc = 0.0, max_rate = 0.0, max_jump = 0.0;
    const double dt = 1e-3;
    for (double t = 0.01; t < defaultDurationS(k); t += 0.0137) {
      const Eigen::Vector3d acc = (sc.v_w(t + dt) - sc.v_w(t - dt)) / (2 * dt);
      max_acc = std::max(max_acc, acc.norm());
      const Eigen::Vector3d w =
          logSO3(sc.T_w_b(t).unitQuaternion().conjugate() * sc.T_w_b(t + dt).unitQuaternion()) / dt;
      const Eigen::Vector3d w2 =
          logSO3(sc.T_w_b(t + dt).unitQuaternion().conjugate() * sc.T_w_b(t + 2 * dt).unitQuaternion()) / dt;
      max_rate = std::max(max_rate, w.norm());
      max_jump = std::max(max_jump, (w2 - w).norm());
    }
    EXPECT_LT(max_acc, 15.0) << scenarioName(k);
    EXPECT_LT(max_rate, 4.0) << scenarioName(k);
    EXPECT_LT(max_jump, 0.05) << scenarioName(k);  // no steps in angular rate
    if (k == ScenarioKind::kAggressive) {
      EXPECT_GT(max_rate, 1.5);  // it is aggressive
    }
  }
}

TEST(SynthScenario, OrbitLooksAtItsCentreAndRevisitComesBack) {
  const Scenario orbit(ScenarioKind::kOrbit);
  for (double t = 0.0; t < 40.0; t += 1.0) {
    const SE3 T = orbit.T_w_c(t);
    const Eigen::Vector3d to_centre = (Eigen::Vector3d::Zero() - T.translation()).normalized();
    EXPECT_GT(T.rotationMatrix().col(2).dot(to_centre), std::cos(2.0 * kPi / 180.0)) << t;
    EXPECT_GT(T.rotationMatrix().col(2).z(), -0.95) << "tilted, not nadir";
  }
  const Scenario rv(ScenarioKind::kRevisit);
  const Eigen::Vector3d start = rv.T_w_c(0.0).translation();
  double far = 0.0;
  for (double t = 0.0; t < 30.0; t += 0.5) far = std::max(far, (rv.T_w_c(t).translation() - start).norm());
  EXPECT_GT(far, 15.0);
  EXPECT_LT((rv.T_w_c(30.0).translation() - start).norm(), 1.0);
}

TEST(SynthScenario, LoopFliesThreeMinutesComesBackAndStaysInsideItsTile) {
  EXPECT_GE(defaultDurationS(ScenarioKind::kLoop), 180.0);
  const TerrainConfig base;
  const TerrainConfig tc = scenarioTerrain(ScenarioKind::kLoop, base);
  EXPECT_LT(tc.rock_density, base.rock_density);
  EXPECT_GT(tc.relief_m, base.relief_m);
  const double period_m = tc.texel_m * static_cast<double>(1 << tc.size_log2);
  const Scenario sc(ScenarioKind::kLoop);
  const Eigen::Vector3d start = sc.T_w_c(0.0).translation();
  int returns = 0;
  bool away = false;
  double extent = 0.0, lo = 1e9, hi = -1e9;
  for (double t = 0.0; t <= defaultDurationS(ScenarioKind::kLoop); t += 0.1) {
    const Eigen::Vector3d p = sc.T_w_c(t).translation();
    const double d = (p - start).head<2>().norm();
    if (d > 20.0) away = true;
    if (away && d < 1.0) {
      ++returns;
      away = false;
    }
    extent = std::max({extent, std::abs(p.x()), std::abs(p.y())});
    lo = std::min(lo, p.z());
    hi = std::max(hi, p.z());
  }
  EXPECT_GE(returns, 3) << "returns over the start";
  EXPECT_GT(hi - lo, 4.0) << "height changes";
  // The rose and the camera's footprint (well under 12 m from the centre at these heights) fit
  // in one tile, so no ground is seen twice at two positions.
  EXPECT_LT(2.0 * (extent + 12.0), period_m);
  // The other scenarios fly over the terrain they are given.
  for (ScenarioKind k : kAll) {
    if (k == ScenarioKind::kLoop) continue;
    const TerrainConfig same = scenarioTerrain(k, base);
    EXPECT_EQ(same.texel_m, base.texel_m);
    EXPECT_EQ(same.relief_m, base.relief_m);
    EXPECT_EQ(same.rock_density, base.rock_density);
    EXPECT_EQ(same.crater_density, base.crater_density);
  }
}

TEST(SynthScenario, ParseNamesAndErrors) {
  for (ScenarioKind k : kAll) {
    auto r = parseScenario(scenarioName(k));
    ASSERT_TRUE(r);
    EXPECT_EQ(*r, k);
  }
  auto bad = parseScenario("spiral");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.status().message().find("'spiral'"), std::string::npos);
  EXPECT_NE(bad.status().message().find("survey"), std::string::npos);
}

TEST(SynthPlan, DroppedFramesAndExposureSteps) {
  SequenceConfig c = shortConfig(ScenarioKind::kHover, 1.0);
  c.drop_every = 4;
  auto steps = parseExposureSteps("0.5:1.5,0.75:0.5");
  ASSERT_TRUE(steps) << steps.status().toString();
  c.exposure_steps = *steps;
  const auto plan = planFrames(c);
  ASSERT_EQ(plan.size(), 70u);
  for (const FramePlan& f : plan) {
    EXPECT_EQ(f.dropped, f.index % 4 == 3) << f.index;
    const double t = static_cast<double>(f.index) / 70.0;
    EXPECT_DOUBLE_EQ(f.gain, t < 0.5 ? 1.0 : (t < 0.75 ? 1.5 : 0.5)) << f.index;
    EXPECT_EQ(f.t_ns, c.t0_ns + std::llround(f.index * 1e9 / 70.0));
  }
  EXPECT_FALSE(parseExposureSteps("1:2,0.5:1"));
  auto e = parseExposureSteps("1:2,x:1");
  ASSERT_FALSE(e);
  EXPECT_NE(e.status().message().find("step 2"), std::string::npos) << e.status().message();
}

TEST(SynthSequence, WritesEurocFolderWithGapsAndGroundTruth) {
  SequenceConfig c = shortConfig(ScenarioKind::kSurvey, 0.2);  // 14 ticks
  c.drop_every = 5;                                            // ticks 4 and 9 dropped
  c.write_depth = true;
  const fs::path out = scratchPath("euroc");
  auto stats = writeSequence(c, out.string());
  ASSERT_TRUE(stats) << stats.status().toString();
  EXPECT_EQ(stats->frames_written, 12);
  EXPECT_EQ(stats->frames_dropped, 2);
  const auto frames = dataLines(out / "mav0/cam0/data.csv");
  ASSERT_EQ(frames.size(), 12u);
  const auto plan = planFrames(c);
  std::vector<std::int64_t> t;
  for (const auto& line : frames) {
    const std::int64_t t_ns = std::stoll(line.substr(0, line.find(',')));
    t.push_back(t_ns);
    EXPECT_EQ(line.substr(line.find(',') + 1), std::to_string(t_ns) + ".png");
    const cv::Mat im =
        cv::imread((out / "mav0/cam0/data" / (std::to_string(t_ns) + ".png")).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(im.type(), CV_8UC1);
    EXPECT_EQ(im.cols, 752);
    EXPECT_EQ(im.rows, 480);
  }
  EXPECT_EQ(t[4] - t[3], plan[5].t_ns - plan[3].t_ns);  // the gap of the dropped tick 4
  EXPECT_EQ(t[3], plan[3].t_ns);
  EXPECT_EQ(t[4], plan[5].t_ns);
  EXPECT_EQ(t[8], plan[10].t_ns);
  // Ground truth: every tick, body poses with the camera at T_WB * T_BS.
  const auto gt = dataLines(out / "mav0/state_groundtruth_estimate0/data.csv");
  ASSERT_EQ(gt.size(), 14u);
  {
    std::stringstream ss(gt[7]);
    std::vector<double> v;
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_GE(v.size(), 8u);
    EXPECT_EQ(std::stoll(gt[7].substr(0, gt[7].find(','))), plan[7].t_ns);
    const SE3 T_w_b = Scenario(ScenarioKind::kSurvey).T_w_b(7.0 / 70.0);
    EXPECT_NEAR(v[1], T_w_b.translation().x(), 1e-6);
    EXPECT_NEAR(v[3], T_w_b.translation().z(), 1e-6);
    EXPECT_NEAR(std::abs(v[4]), std::abs(T_w_b.unitQuaternion().w()), 1e-6);
  }
  const std::string yaml = readFile(out / "mav0/cam0/sensor.yaml");
  EXPECT_NE(yaml.find("T_BS"), std::string::npos);
  EXPECT_NE(yaml.find("458.654"), std::string::npos);
  // Depth: one 16-bit map per image, in mm, matching an in-process render.
  const auto depth_lines = dataLines(out / "mav0/depth0/data.csv");
  ASSERT_EQ(depth_lines.size(), 12u);
  const cv::Mat dm =
      cv::imread((out / "mav0/depth0/data" / (std::to_string(t[0]) + ".png")).string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(dm.type(), CV_16UC1);
  TerrainConfig tc = c.terrain;
  tc.seed = c.seed;
  auto terrain = Terrain::generate(tc);
  ASSERT_TRUE(terrain);
  auto r = Renderer::create(**terrain, c.camera);
  ASSERT_TRUE(r);
  Image8 im(752, 480);
  ImageT<float> depth(752, 480);
  ASSERT_TRUE(
      (*r)->render(Scenario(ScenarioKind::kSurvey).T_w_c(0.0), frameParams(c, plan[0]), im.view(), depth.view()));
  EXPECT_NEAR(dm.at<std::uint16_t>(240, 376) * 1e-3, depth.view().at(376, 240), 6e-4);
  EXPECT_NEAR(dm.at<std::uint16_t>(20, 20) * 1e-3, depth.view().at(20, 20), 6e-4);
  const cv::Mat first =
      cv::imread((out / "mav0/cam0/data" / (std::to_string(t[0]) + ".png")).string(), cv::IMREAD_UNCHANGED);
  EXPECT_TRUE(std::equal(im.data(), im.data() + 752 * 480, first.data));
  fs::remove_all(out);
}

TEST(SynthSequence, BytesDoNotDependOnThreadCount) {
  SequenceConfig c = shortConfig(ScenarioKind::kAggressive, 0.1);
  c.read_noise_dn = 2.0;
  c.motion_blur = true;
  c.threads = 1;
  const fs::path a = scratchPath("threads1"), b = scratchPath("threads2");
  ASSERT_TRUE(writeSequence(c, a.string()));
  c.threads = 2;
  ASSERT_TRUE(writeSequence(c, b.string()));
  const auto sa = snapshot(a), sb = snapshot(b);
  ASSERT_EQ(sa.size(), sb.size());
  EXPECT_GT(sa.size(), 7u);
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].first, sb[i].first);
    EXPECT_TRUE(sa[i].second == sb[i].second) << sa[i].first;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

// Many small frames over an odd number of workers: workers run ahead of the writer and must
// neither deadlock on the slot ring nor reorder frames.
TEST(SynthSequence, ManyWorkersManyFramesMatchOneWorker) {
  SequenceConfig c = shortConfig(ScenarioKind::kAggressive, 1.5);
  c.camera.width = 94;
  c.camera.height = 60;
  c.camera.fx = c.camera.fy = 57.0;
  c.camera.cx = 46.5;
  c.camera.cy = 29.5;
  c.camera.distortion = DistortionModel::kNone;
  const fs::path a = scratchPath("workers1"), b = scratchPath("workers3");
  c.threads = 1;
  auto ra = writeSequence(c, a.string());
  ASSERT_TRUE(ra) << ra.status().toString();
  c.threads = 3;
  auto rb = writeSequence(c, b.string());
  ASSERT_TRUE(rb) << rb.status().toString();
  EXPECT_EQ(rb->frames_written, 105);
  const auto sa = snapshot(a), sb = snapshot(b);
  ASSERT_EQ(sa.size(), sb.size());
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].first, sb[i].first);
    EXPECT_TRUE(sa[i].second == sb[i].second) << sa[i].first;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SynthSequence, ExposureStepChangesBrightnessAtTheStep) {
  SequenceConfig c = shortConfig(ScenarioKind::kHover, 0.3);
  c.exposure_steps = {{0.1, 1.4}, {0.2, 0.7}};
  const fs::path out = scratchPath("exposure");
  ASSERT_TRUE(writeSequence(c, out.string()));
  const auto frames = dataLines(out / "mav0/cam0/data.csv");
  ASSERT_EQ(frames.size(), 21u);
  const auto meanAt = [&](std::size_t i) {
    const std::string name = frames[i].substr(frames[i].find(',') + 1);
    return cv::mean(cv::imread((out / "mav0/cam0/data" / name).string(), cv::IMREAD_UNCHANGED))[0];
  };
  // Ticks 6 (t = 0.0857 s) and 7 (0.1 s) straddle the first step, 13 and 14 the second.
  EXPECT_NEAR(meanAt(7) / meanAt(6), 1.4, 0.03);
  EXPECT_NEAR(meanAt(14) / meanAt(13), 0.7 / 1.4, 0.02);
  EXPECT_NEAR(meanAt(5) / meanAt(6), 1.0, 0.01);
  fs::remove_all(out);
}

TEST(SynthSequence, BadConfigAndUnwritableFolder) {
  SequenceConfig c = shortConfig(ScenarioKind::kHover, 0.05);
  c.rate_hz = -3.0;
  auto r = writeSequence(c, scratchPath("bad").string());
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find("rate"), std::string::npos);
  c.rate_hz = 70.0;
  const fs::path file = scratchPath("a_file");
  std::ofstream(file) << "x";
  r = writeSequence(c, (file / "sub").string());
  ASSERT_FALSE(r);
  EXPECT_NE(r.status().message().find((file / "sub").string()), std::string::npos) << r.status().message();
  fs::remove(file);
}

// ------------------------------------------------------------------------------------------
// The CLI

int run(const std::string& args, std::string* output) {
  const fs::path log = scratchPath("cli_log");
  const std::string cmd = testsupport::binaryCommand(FLYVO_SYNTH_EXE) + " " + args + " > " + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  if (output != nullptr) *output = readFile(log);
  fs::remove(log);
  return rc;
}

TEST(SynthCli, TwoRunsGiveIdenticalFiles) {
  const fs::path a = scratchPath("cli_a"), b = scratchPath("cli_b");
  std::string out;
  ASSERT_EQ(run("--scenario orbit --seed 3 --duration 0.1 --noise 1.5 --depth --out " + a.string(), &out), 0) << out;
  EXPECT_NE(out.find("7 frames written"), std::string::npos) << out;
  ASSERT_EQ(run("--scenario orbit --seed 3 --duration 0.1 --noise 1.5 --depth --out " + b.string(), &out), 0) << out;
  const auto sa = snapshot(a), sb = snapshot(b);
  ASSERT_EQ(sa.size(), sb.size());
  EXPECT_EQ(sa.size(), 7u * 2 + 7);  // images, depth maps, 3 csv, 3 yaml, body.yaml
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].first, sb[i].first);
    EXPECT_TRUE(sa[i].second == sb[i].second) << sa[i].first;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SynthCli, BadArgumentsGiveClearErrors) {
  std::string out;
  const std::string unused = scratchPath("cli_unused").string();  // never created: each run fails first
  EXPECT_NE(run("--scenario spiral --out " + unused, &out), 0);
  EXPECT_NE(out.find("unknown scenario 'spiral'"), std::string::npos) << out;
  EXPECT_NE(run("--scenario survey --duration -5 --out " + unused, &out), 0);
  EXPECT_NE(out.find("--duration -5"), std::string::npos) << out;
  EXPECT_NE(run("--scenario survey --drop-every 1 --out " + unused, &out), 0);
  EXPECT_NE(out.find("--drop-every"), std::string::npos) << out;
  EXPECT_NE(run("--scenario survey --frobnicate", &out), 0);
  EXPECT_NE(out.find("unknown argument '--frobnicate'"), std::string::npos) << out;
  EXPECT_NE(run("--scenario survey", &out), 0);
  EXPECT_NE(out.find("--out is required"), std::string::npos) << out;
  const fs::path file = scratchPath("cli_file");
  std::ofstream(file) << "x";
  EXPECT_NE(run("--scenario hover --duration 0.05 --out " + (file / "d").string(), &out), 0);
  EXPECT_NE(out.find((file / "d").string()), std::string::npos) << out;
  fs::remove(file);
  EXPECT_FALSE(fs::exists(unused));
}

}  // namespace
}  // namespace flyvo::synth
