// The onboard binary's YAML configuration: one test per kind of bad input, each checking the
// message (key path, file:line:column, what was expected), a full valid file, the printed
// effective configuration reading back to the same values, and the shipped example configs.

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "config.h"
#include "data.h"
#include "temp_dir.h"

namespace flyvo::app {
namespace {

namespace fs = std::filesystem;

using testsupport::dataDir;

class AppConfigTest : public testsupport::TempDirTest {
 protected:
  // The one error message for `text`, or a failure when it parses.
  std::string errorOf(const std::string& text) {
    const std::string path = write("bad.yaml", text);
    auto r = loadConfig(path);
    EXPECT_FALSE(r) << "parsed although it should not:\n" << text;
    if (r) return "";
    EXPECT_NE(r.status().message().find(path), std::string::npos) << r.status().message();
    return r.status().message();
  }
};

TEST_F(AppConfigTest, UnknownKeyNamesKeyLineAndNearestKey) {
  const std::string m = errorOf("tracker:\n  min_inliers: 30\n  min_inlier: 30\n");
  EXPECT_NE(m.find("bad.yaml:3:3: tracker.min_inlier: unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("did you mean 'tracker.min_inliers'?"), std::string::npos) << m;
  const std::string top = errorOf("trackers:\n  min_inliers: 30\n");
  EXPECT_NE(top.find(":1:1: trackers: unknown key"), std::string::npos) << top;
}

TEST_F(AppConfigTest, OutOfRangeNamesKeyLineAndRange) {
  const std::string m = errorOf("# comment\ntracker:\n  min_inliers: 3\n");
  EXPECT_NE(m.find("bad.yaml:3:16: tracker.min_inliers: 3 is out of range: expected an integer in [6, 10000]"),
            std::string::npos)
      << m;
  const std::string port = errorOf("outputs:\n  mavlink:\n    port: 70000\n");
  EXPECT_NE(port.find(":3:11: outputs.mavlink.port: 70000 is out of range"), std::string::npos) << port;
}

TEST_F(AppConfigTest, RangesAndRulesOfTheStructs) {
  // The initialiser's ranges come from its own description (initializer_params.h), checked at
  // the value as the reader checks every range.
  const std::string m = errorOf("initializer:\n  min_tracks: 10\n  fast_threshold: 0\n");
  EXPECT_NE(m.find("bad.yaml:3:19: initializer.fast_threshold: 0 is out of range: expected an integer in [1, 254]"),
            std::string::npos)
      << m;
  const std::string d = errorOf("tracker:\n  depth_filter:\n    capacity: 0\n");
  EXPECT_NE(d.find(":3:15: tracker.depth_filter.capacity: 0 is out of range"), std::string::npos) << d;
  // A rule between two keys, from TrackerConfig::validate(), points at the key it names.
  const std::string t = errorOf("tracker:\n  pyramid_levels: 3\n  align:\n    max_level: 4\n");
  EXPECT_NE(t.find(":4:5: tracker.align.max_level: "), std::string::npos) << t;
  EXPECT_NE(t.find("must be below pyramid_levels = 3"), std::string::npos) << t;
  const std::string k = errorOf("initializer:\n  klt_window_px: 20\n");
  EXPECT_NE(k.find(":2:3: initializer.klt_window_px: "), std::string::npos) << k;
  EXPECT_NE(k.find("must be odd"), std::string::npos) << k;
  write("voc.bin", "the config only checks that the file exists\n");
  const std::string r =
      errorOf("relocalisation:\n  vocabulary: voc.bin\n  min_matches: 20\n  min_ransac_inliers: 30\n");
  EXPECT_NE(r.find(":4:3: relocalisation.min_ransac_inliers: "), std::string::npos) << r;
  EXPECT_NE(r.find("must not be above min_matches = 20"), std::string::npos) << r;
}

TEST_F(AppConfigTest, DuplicateKeyNamesBothLines) {
  const std::string m = errorOf("tracker:\n  min_inliers: 30\n  max_features: 200\n  min_inliers: 40\n");
  EXPECT_NE(m.find("bad.yaml:4:3: tracker.min_inliers: duplicate key: also given at line 2"), std::string::npos) << m;
  // A section given twice would merge silently: refused as well, the first line named.
  const std::string section =
      errorOf("tracker: {min_inliers: 30}\npipeline: {threaded: false}\ntracker: {max_features: 200}\n");
  EXPECT_NE(section.find("bad.yaml:3:1: tracker: duplicate key: also given at line 1"), std::string::npos) << section;
  const std::string top = errorOf("camera: {backend: synth}\ncamera: {backend: synth}\n");
  EXPECT_NE(top.find(":2:1: camera: duplicate key: also given at line 1"), std::string::npos) << top;
}

TEST_F(AppConfigTest, AFolderOrADeviceAsTheConfigurationIsRefused) {
  auto folder = loadConfig(dir_.string());
  ASSERT_FALSE(folder);
  EXPECT_EQ(folder.status().message(), dir_.string() + ": is a folder, expected a configuration file (YAML)");
  auto device = loadConfig("/dev/null");
  ASSERT_FALSE(device);
  EXPECT_NE(device.status().message().find("/dev/null: is not a regular file"), std::string::npos)
      << device.status().message();
  auto missing = loadConfig((dir_ / "nope.yaml").string());
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.status().message().find("nope.yaml: no such file"), std::string::npos)
      << missing.status().message();
}

TEST_F(AppConfigTest, MissingCalibrationFileIsNamed) {
  const std::string m = errorOf("camera:\n  backend: synth\n  calibration: calib/cam0.yaml\n");
  EXPECT_NE(m.find("bad.yaml:3:16: camera.calibration: file 'calib/cam0.yaml'"), std::string::npos) << m;
  EXPECT_NE(m.find("not found"), std::string::npos) << m;
  // Relative to the config's folder: the resolved path is shown too.
  EXPECT_NE(m.find((dir_ / "calib" / "cam0.yaml").string()), std::string::npos) << m;
  const std::string live = errorOf("camera:\n  backend: v4l2\n");
  EXPECT_NE(live.find("camera.calibration: required for camera.backend v4l2"), std::string::npos) << live;
}

TEST_F(AppConfigTest, MissingDatasetIsNamed) {
  const std::string m = errorOf("camera:\n  backend: replay\n  dataset: ${FLYVO_DATA_DIR}/no_such_dataset\n");
  EXPECT_NE(m.find(":3:12: camera.dataset: path '${FLYVO_DATA_DIR}/no_such_dataset'"), std::string::npos) << m;
  EXPECT_NE(m.find("not found"), std::string::npos) << m;
  const std::string none = errorOf("camera:\n  backend: replay\n");
  EXPECT_NE(none.find("camera.dataset: required for camera.backend replay"), std::string::npos) << none;
}

TEST_F(AppConfigTest, UnknownBackendListsTheKnownOnes) {
  const std::string m = errorOf("camera:\n  backend: usb3\n");
  EXPECT_NE(m.find("bad.yaml:2:12: camera.backend: unknown value 'usb3': expected one of synth, replay, v4l2, aravis"),
            std::string::npos)
      << m;
}

TEST_F(AppConfigTest, WrongTypeSaysWhatWasExpected) {
  const std::string b = errorOf("pipeline:\n  threaded: 3\n");
  EXPECT_NE(b.find(":2:13: pipeline.threaded: expected true or false, got '3'"), std::string::npos) << b;
  const std::string q = errorOf("tracker:\n  min_inliers: \"30\"\n");
  EXPECT_NE(q.find("tracker.min_inliers: expected an integer in [6, 10000], got the string \"30\""), std::string::npos)
      << q;
  const std::string f = errorOf("tracker:\n  min_inliers: 30.5\n");
  EXPECT_NE(f.find("tracker.min_inliers: expected an integer"), std::string::npos) << f;
  const std::string l = errorOf("camera:\n  fps: [70]\n");
  EXPECT_NE(l.find("camera.fps: expected a number in [1, 1000], got a list"), std::string::npos) << l;
  const std::string s = errorOf("tracker: 5\n");
  EXPECT_NE(s.find(":1:10: tracker: expected a map of keys, got '5'"), std::string::npos) << s;
  const std::string n = errorOf("camera:\n  fps:\n");
  EXPECT_NE(n.find("camera.fps: has no value"), std::string::npos) << n;
  const std::string a = errorOf("outputs:\n  mavlink:\n    address: localhost\n");
  EXPECT_NE(a.find("outputs.mavlink.address: 'localhost' is not an IPv4 address"), std::string::npos) << a;
}

TEST_F(AppConfigTest, KeyOfAnotherBackendIsRefused) {
  const std::string m = errorOf("camera:\n  backend: synth\n  dataset: .\n");
  EXPECT_NE(m.find(":3:3: camera.dataset: only used by camera.backend replay, but camera.backend is synth"),
            std::string::npos)
      << m;
}

TEST_F(AppConfigTest, UnsetVariableAndBadYamlAreNamed) {
  const std::string v = errorOf("outputs:\n  trajectory: ${FLYVO_NO_SUCH_VARIABLE}/t.tum\n");
  EXPECT_NE(v.find("outputs.trajectory: environment variable FLYVO_NO_SUCH_VARIABLE"), std::string::npos) << v;
  const std::string y = errorOf("camera:\n  backend: [synth\n");
  EXPECT_NE(y.find("not valid YAML"), std::string::npos) << y;
  const std::string o = errorOf("outputs:\n  trajectory: no_such_folder/t.tum\n");
  EXPECT_NE(o.find("outputs.trajectory: folder"), std::string::npos) << o;
  EXPECT_NE(o.find("does not exist"), std::string::npos) << o;
  auto missing = loadConfig((dir_ / "absent.yaml").string());
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.status().message().find("absent.yaml: no such file, expected a configuration file"),
            std::string::npos)
      << missing.status().message();
}

TEST_F(AppConfigTest, FullValidConfigSetsEveryField) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");
  fs::create_directories(dir_ / "out");
  write("cam.yaml", "placeholder: the config only checks that the file exists\n");
  const std::string path = write("full.yaml", R"(
camera:
  backend: replay
  dataset: ${FLYVO_DATA_DIR}/euroc_v1_01_easy_micro
  calibration: cam.yaml
  paced: false
  speed: 2.5
  buffer_count: 6
  first_frame: 3
  max_frames: 50
pipeline: {frame_slots: 5, pose_ring: 128, mapper_slots: 2, threaded: false, flush_period_s: 0.5}
odometry: {lost_reinit_frames: 12}
relocalisation: {max_keyframes: 40, refine_matches: false}
tracker:
  pyramid_levels: 4
  min_inliers: 25
  max_features: 180
  max_corners: 250
  keyframe_distance_ratio: 0.2
  constant_velocity_prior: no
  align: {max_level: 3, min_level: 1, robust_scale: 2.5}
  depth_filter: {capacity: 1500, convergence_ratio: 150}
initializer: {min_median_disparity_px: 30, homography_ratio: 0.5, prefer_facing_plane: false}
threads:
  tracker: {fifo_priority: 60, cpu: 2}
  output: {cpu: 0}
outputs:
  trajectory: out/trajectory.tum
  perf_csv: /tmp/perf.csv
  mavlink:
    enabled: true
    address: 192.168.1.20
    port: 14550
    system_id: 42
    vision_position_estimate: true
    world_frame: enu
    T_frd_cam: [1, 0, 0, 0.1,  0, 1, 0, 0.2,  0, 0, 1, 0.3,  0, 0, 0, 1]
)");
  auto r = loadConfig(path);
  ASSERT_TRUE(r) << r.status().toString();
  const AppConfig& c = *r;
  EXPECT_EQ(c.camera.backend, Backend::kReplay);
  EXPECT_EQ(c.camera.dataset, (dataDir() / "euroc_v1_01_easy_micro").lexically_normal().string());
  EXPECT_EQ(c.camera.calibration, (dir_ / "cam.yaml").string());
  EXPECT_FALSE(c.camera.paced);
  EXPECT_DOUBLE_EQ(c.camera.speed, 2.5);
  EXPECT_EQ(c.camera.buffer_count, 6);
  EXPECT_EQ(c.camera.first_frame, 3);
  EXPECT_EQ(c.camera.max_frames, 50);
  EXPECT_EQ(c.pipeline.relocaliser.max_keyframes, 40);
  EXPECT_FALSE(c.pipeline.relocaliser.refine_matches);
  EXPECT_EQ(c.pipeline.frame_slots, 5);
  EXPECT_EQ(c.pipeline.pose_ring, 128);
  EXPECT_EQ(c.pipeline.mapper_slots, 2);
  EXPECT_FALSE(c.pipeline.threaded);
  EXPECT_DOUBLE_EQ(c.pipeline.flush_period_s, 0.5);
  EXPECT_EQ(c.pipeline.odometry.lost_reinit_frames, 12);
  const frontend::TrackerConfig& t = c.pipeline.odometry.tracker;
  EXPECT_EQ(t.pyramid_levels, 4);
  EXPECT_EQ(t.min_inliers, 25);
  EXPECT_EQ(t.reproject.max_features, 180);
  EXPECT_EQ(t.detector.max_corners, 250);
  EXPECT_DOUBLE_EQ(t.keyframe_distance_ratio, 0.2);
  EXPECT_FALSE(t.constant_velocity_prior);
  EXPECT_EQ(t.align.max_level, 3);
  EXPECT_EQ(t.align.min_level, 1);
  EXPECT_FLOAT_EQ(t.align.robust_scale, 2.5f);
  EXPECT_EQ(t.depth_filter.capacity, 1500);
  EXPECT_DOUBLE_EQ(t.depth_filter.convergence_ratio, 150.0);
  EXPECT_DOUBLE_EQ(c.pipeline.odometry.initializer.min_median_disparity_px, 30.0);
  EXPECT_FALSE(c.pipeline.odometry.initializer.prefer_facing_plane);
  EXPECT_EQ(c.pipeline.tracker_thread.fifo_priority, 60);
  EXPECT_EQ(c.pipeline.tracker_thread.cpu, 2);
  EXPECT_EQ(c.pipeline.output_thread.cpu, 0);
  EXPECT_EQ(c.pipeline.mapper_thread.cpu, -1);
  EXPECT_EQ(c.outputs.trajectory, (dir_ / "out" / "trajectory.tum").string());
  EXPECT_EQ(c.outputs.perf_csv, "/tmp/perf.csv");
  const MavlinkSettings& m = c.outputs.mavlink;
  EXPECT_TRUE(m.enabled);
  EXPECT_EQ(m.address, "192.168.1.20");
  EXPECT_EQ(m.port, 14550);
  EXPECT_EQ(m.system_id, 42);
  EXPECT_EQ(m.component_id, 197);
  EXPECT_TRUE(m.vision_position_estimate);
  EXPECT_EQ(m.world_frame, WorldFrame::kEnu);
  EXPECT_LT((m.T_frd_cam.translation() - Eigen::Vector3d(0.1, 0.2, 0.3)).norm(), 1e-15);
}

TEST_F(AppConfigTest, DefaultsAndRpyMount) {
  const std::string path =
      write("min.yaml", "outputs:\n  mavlink:\n    T_frd_cam: {translation: [0.1, 0, 0], rpy_deg: [0, 90, 0]}\n");
  auto r = loadConfig(path);
  ASSERT_TRUE(r) << r.status().toString();
  EXPECT_EQ(r->camera.backend, Backend::kSynth);
  EXPECT_EQ(r->camera.scenario, "survey");
  EXPECT_TRUE(r->camera.paced);
  EXPECT_EQ(r->pipeline.odometry.tracker.min_inliers, frontend::TrackerConfig{}.min_inliers);
  // Pitch +90 deg turns the camera's optical axis (z) to body forward.
  const Eigen::Vector3d z = r->outputs.mavlink.T_frd_cam.rotationMatrix() * Eigen::Vector3d::UnitZ();
  EXPECT_LT((z - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
}

TEST_F(AppConfigTest, PrintedConfigReadsBackToTheSameValues) {
  write("cam.yaml", "x: 1\n");
  const std::string path = write("c.yaml", R"(
camera: {backend: synth, calibration: cam.yaml, scenario: orbit, seed: 7, duration_s: 3, noise_dn: 1.5}
tracker: {min_inliers: 40, align: {robust_scale: 2.75}}
outputs:
  mavlink: {enabled: true, port: 14600, T_frd_cam: {translation: [0.01, 0.02, 0.03], rpy_deg: [10, -20, 30]}}
)");
  auto a = loadConfig(path);
  ASSERT_TRUE(a) << a.status().toString();
  const std::string printed = formatConfig(*a);
  // Every key of the synth backend is there, defaults included; replay's are not.
  for (const char* key : {"backend: \"synth\"", "scenario: \"orbit\"", "seed: 7", "min_inliers: 40",
                          "robust_scale: 2.75", "lost_reinit_frames: 35", "fifo_priority: 0", "capacity: 2000",
                          "ransac_iterations: 2000", "vision_position_estimate: false", "port: 14600"}) {
    EXPECT_NE(printed.find(key), std::string::npos) << key << "\n" << printed;
  }
  EXPECT_EQ(printed.find("dataset:"), std::string::npos) << printed;
  const std::string again_path = write("printed.yaml", printed);
  auto b = loadConfig(again_path);
  ASSERT_TRUE(b) << b.status().toString() << "\n" << printed;
  std::string reprinted = formatConfig(*b);
  // Only the header line (the file name) differs.
  EXPECT_EQ(printed.substr(printed.find('\n')), reprinted.substr(reprinted.find('\n')));
  EXPECT_EQ(b->camera.seed, 7);
  EXPECT_FLOAT_EQ(b->pipeline.odometry.tracker.align.robust_scale, 2.75f);
  EXPECT_LT((b->outputs.mavlink.T_frd_cam.matrix() - a->outputs.mavlink.T_frd_cam.matrix()).norm(), 1e-12);
}

TEST(AppConfigExamples, ShippedConfigsAreValid) {
  FLYVO_REQUIRE_DATA("euroc_v1_01_easy_micro");  // the replay example's dataset must exist
  const fs::path dir = fs::path(FLYVO_APP_CONFIG_DIR);
  int n = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    auto r = loadConfig(entry.path().string(), {{{"FLYVO_DATA_DIR", dataDir()}}});
    EXPECT_TRUE(r) << entry.path() << ": " << r.status().toString();
    ++n;
  }
  EXPECT_GE(n, 2);
}

}  // namespace
}  // namespace flyvo::app
