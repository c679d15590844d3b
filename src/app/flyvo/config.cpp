#include "config.h"

#include <fstream>
#include <sstream>

#include <Eigen/Geometry>

#include "flyvo/config/yaml/reader.h"
#include "flyvo/core/file.h"
#include "flyvo/frontend/tracker_params.h"
#include "flyvo/initializer/initializer_params.h"
#include "flyvo/loop/loop_params.h"
#include "flyvo/mapping/depth_filter_params.h"
#include "flyvo/odometry/odometry_params.h"
#include "flyvo/pipeline/pipeline_params.h"
#include "flyvo/reloc/relocaliser_params.h"

#ifndef FLYVO_DEFAULT_DATA_DIR
#define FLYVO_DEFAULT_DATA_DIR ""
#endif

namespace flyvo::app {

namespace {

constexpr const char* kBackends[] = {"synth", "replay", "v4l2", "aravis"};
constexpr const char* kWorldFrames[] = {"first_camera", "enu", "ned"};
constexpr const char* kScenarios[] = {"hover", "survey", "orbit", "aggressive", "revisit", "rover", "loop"};
constexpr const char* kPixelFormats[] = {"gray8", "gray16", "yuyv", "uyvy"};

constexpr unsigned only(Backend b) { return 1u << static_cast<unsigned>(b); }
constexpr unsigned only(Backend a, Backend b) { return only(a) | only(b); }

}  // namespace

const char* backendName(Backend backend) {
  const auto i = static_cast<std::size_t>(backend);
  return i < std::size(kBackends) ? kBackends[i] : "?";
}

// The app's own settings (flyvo/config/param.h); `scope` names the camera backends a key is
// for.
template <class V, class C>
requires config::Describes<C, CameraSettings>
void visitParams(V& v, C& c) {
  using B = Backend;
  using config::Kind;
  constexpr unsigned kLive = only(B::kV4l2, B::kAravis);
  v(c.backend, {.key = "backend", .kind = Kind::kChoice, .choices = kBackends});
  v(c.calibration,
    {.key = "calibration", .help = "flyvo camera YAML; empty: the backend's own", .kind = Kind::kInputFile});
  v(c.fps, {.key = "fps", .lo = 1.0, .hi = 1000.0, .unit = "Hz", .scope = only(B::kSynth) | kLive});
  v(c.paced, {.key = "paced", .help = "deliver at the recorded rate", .scope = only(B::kSynth, B::kReplay)});
  v(c.speed,
    {.key = "speed", .lo = 0.01, .hi = 100.0, .unit = "x recorded rate", .scope = only(B::kSynth, B::kReplay)});
  v(c.buffer_count, {.key = "buffer_count", .lo = 2, .hi = 64});
  v(c.dataset, {.key = "dataset", .kind = Kind::kInputPath, .scope = only(B::kReplay)});
  v(c.first_frame, {.key = "first_frame", .lo = 0, .hi = 1e9, .scope = only(B::kReplay)});
  v(c.max_frames, {.key = "max_frames", .lo = 0, .hi = 1e9, .unit = "0 = all", .scope = only(B::kReplay)});
  v(c.scenario, {.key = "scenario", .kind = Kind::kChoice, .choices = kScenarios, .scope = only(B::kSynth)});
  v(c.seed, {.key = "seed", .lo = 0, .hi = 4294967295.0, .scope = only(B::kSynth)});
  v(c.duration_s,
    {.key = "duration_s", .lo = -1.0, .hi = 36000.0, .unit = "s, < 0 = the scenario's", .scope = only(B::kSynth)});
  v(c.noise_dn, {.key = "noise_dn", .lo = 0.0, .hi = 100.0, .unit = "grey levels", .scope = only(B::kSynth)});
  v(c.motion_blur, {.key = "motion_blur", .scope = only(B::kSynth)});
  v(c.drop_every, {.key = "drop_every", .lo = 0, .hi = 1e6, .unit = "0 = none", .scope = only(B::kSynth)});
  v(c.device, {.key = "device", .help = "v4l2: /dev/video0 by default; aravis: the first camera", .scope = kLive});
  v(c.pixel_format, {.key = "pixel_format", .kind = Kind::kChoice, .choices = kPixelFormats, .scope = kLive});
  v(c.exposure_us, {.key = "exposure_us", .lo = 0.0, .hi = 1e7, .unit = "us, 0 = the device's", .scope = kLive});
  v(c.gain_db, {.key = "gain_db", .lo = -1.0, .hi = 100.0, .unit = "dB, < 0 = the device's", .scope = kLive});
}

template <class V, class C>
requires config::Describes<C, MavlinkSettings>
void visitParams(V& v, C& c) {
  using config::Kind;
  v(c.enabled, {.key = "enabled"});
  v(c.address, {.key = "address", .kind = Kind::kAddress});
  v(c.port, {.key = "port", .lo = 1, .hi = 65535});
  v(c.bind_address, {.key = "bind_address", .kind = Kind::kAddress});
  v(c.bind_port, {.key = "bind_port", .lo = 0, .hi = 65535, .unit = "0 = any"});
  v(c.system_id, {.key = "system_id", .lo = 1, .hi = 255});
  v(c.component_id, {.key = "component_id", .lo = 1, .hi = 255});
  v(c.odometry, {.key = "odometry", .help = "send ODOMETRY"});
  v(c.vision_position_estimate, {.key = "vision_position_estimate", .help = "send VISION_POSITION_ESTIMATE"});
  v(c.world_frame, {.key = "world_frame", .kind = Kind::kChoice, .choices = kWorldFrames});
  v(c.T_frd_cam, {.key = "T_frd_cam", .help = "camera to body FRD"});
}

template <class V, class C>
requires config::Describes<C, OutputSettings>
void visitParams(V& v, C& c) {
  using config::Kind;
  v(c.trajectory, {.key = "trajectory", .help = "TUM log; empty: none", .kind = Kind::kOutputFile});
  v(c.perf_csv, {.key = "perf_csv", .help = "perf counters at exit; empty: none", .kind = Kind::kOutputFile});
  v.section("mavlink", c.mavlink);
}

SE3 defaultT_frd_cam() {
  // Camera x (image right) = body right, camera y (image down) = body backward, z = down.
  Eigen::Matrix3d R_b_c;
  R_b_c << 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  return SE3(R_b_c, Eigen::Vector3d(0.03, 0.0, 0.05));
}

namespace {

// The document: which struct's keys stand under which section; `replay`: only those
// flyvo-replay uses.
config::Table documentTable(AppConfig& c, bool replay = false) {
  config::Table t;
  pipeline::PipelineConfig& pc = c.pipeline;
  if (!replay) {
    t.section("camera", c.camera);
    t.section("pipeline", pc);
  }
  t.section("odometry", pc.odometry);
  t(pc.vocabulary_path, {.key = "relocalisation.vocabulary",
                         .help = "BoW vocabulary; empty: no relocalisation",
                         .kind = config::Kind::kInputFile});
  t.section("relocalisation", pc.relocaliser);
  t.section("tracker", pc.odometry.tracker);
  t.section("tracker.depth_filter", pc.odometry.tracker.depth_filter);
  t.section("initializer", pc.odometry.initializer);
  t.section("loop_closure", pc.loop_closure);
  if (replay) return t;
  t.section("threads.camera", pc.camera_thread);
  t.section("threads.tracker", pc.tracker_thread);
  t.section("threads.mapper", pc.mapper_thread);
  t.section("threads.output", pc.output_thread);
  t.section("threads.loop", pc.loop_thread);
  t.section("outputs", c.outputs);
  return t;
}

// What no single key's range says: keys of another backend, inputs a backend needs, and each
// struct's validate() (its rules between keys), pointed at the key it names.
Status finish(AppConfig& c, const config::Table& t, const std::string& path) {
  const Backend backend = c.camera.backend;
  for (const config::Entry& e : t.entries()) {
    if (e.set && e.param.scope != 0 && (e.param.scope & only(backend)) == 0) {
      std::string list;
      for (std::size_t b = 0; b < std::size(kBackends); ++b) {
        if (e.param.scope & (1u << b)) list += (list.empty() ? "" : " or ") + std::string(kBackends[b]);
      }
      return config::keyError(
          path, e, "only used by camera.backend " + list + ", but camera.backend is " + backendName(backend));
    }
  }
  if (backend == Backend::kReplay && c.camera.dataset.empty()) {
    return Status(Errc::kInvalid, path + ": camera.dataset: required for camera.backend replay (a dataset folder)");
  }
  if ((backend == Backend::kV4l2 || backend == Backend::kAravis) && c.camera.calibration.empty()) {
    return Status(Errc::kInvalid, path + ": camera.calibration: required for camera.backend " + backendName(backend) +
                                      " (a flyvo camera YAML)");
  }
  if (backend == Backend::kV4l2 && c.camera.device.empty()) c.camera.device = "/dev/video0";
  const frontend::TrackerConfig& tc = c.pipeline.odometry.tracker;
  const std::initializer_list<config::Alias> aliases = {{"TrackerConfig.", "tracker."},
                                                        {"DepthFilterConfig.", "tracker.depth_filter."},
                                                        {"InitializerConfig.", "initializer."},
                                                        {"OdometryConfig.", "odometry."},
                                                        {"relocaliser.", "relocalisation."},
                                                        {"PipelineConfig.", "pipeline."},
                                                        {"threads.", "threads."}};
  if (Status s = config::locate(tc.depth_filter.validate(), t, path, aliases); !s) return s;
  if (Status s = config::locate(c.pipeline.validate(), t, path, aliases); !s) return s;
  // Also without relocalisation.vocabulary: flyvo-replay relocalises with its default one.
  if (Status s = config::locate(c.pipeline.relocaliser.validate(), t, path, aliases); !s) return s;
  if (tc.align.min_level > tc.align.max_level) {
    return config::keyError(path, *t.find("tracker.align.min_level"),
                            "must not be above tracker.align.max_level = " + std::to_string(tc.align.max_level));
  }
  return Status::ok();
}

}  // namespace

Result<AppConfig> parseConfig(const std::string& text, const std::string& path, const LoadOptions& options) {
  AppConfig c;
  c.path = path;
  c.outputs.mavlink.T_frd_cam = defaultT_frd_cam();
  config::Table t = documentTable(c);
  config::yaml::ReadOptions ro;
  ro.env = options.env;
  ro.fallback = {{"FLYVO_DATA_DIR", FLYVO_DEFAULT_DATA_DIR}};
  if (Status s = config::yaml::readYaml(text, path, t, ro); !s) return s;
  if (Status s = finish(c, t, path); !s) return s;
  return c;
}

Result<AppConfig> loadConfig(const std::string& path, const LoadOptions& options) {
  // A configuration is a few kilobytes; the budget keeps a wrong path from being read whole.
  constexpr std::uintmax_t kMaxConfigBytes = std::uintmax_t{1} << 20;
  if (Status s = checkInputFile(path, "configuration file (YAML)", kMaxConfigBytes); !s) return s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(Errc::kIo, path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseConfig(ss.str(), path, options);
}

std::string formatConfig(const AppConfig& config) {
  AppConfig c = config;
  const config::Table t = documentTable(c);
  return config::formatYaml(t, only(c.camera.backend), "# flyvo effective configuration (" + config.path + ")\n");
}

std::string formatReplayConfig(const AppConfig& config) {
  AppConfig c = config;
  const config::Table t = documentTable(c, true);
  return config::formatYaml(t, 0, "# flyvo-replay effective configuration (" + config.path + ")\n");
}

}  // namespace flyvo::app
