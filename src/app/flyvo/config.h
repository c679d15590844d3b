#pragma once
// flyvo's YAML configuration (flyvo-replay reads the same file): one file, loaded and validated
// once at start-up, printed once, then frozen.
//
// The document is made of the config structs' own descriptions (flyvo/config/param.h; each
// key's type, default, range, unit and help, written once beside its struct) under their
// sections, and the app's camera and output settings described here. The YAML reader
// (flyvo/config/yaml/reader.h) gives ONE message naming the file, line and column, the key path and
// what was expected; on top of it this document refuses a key of another camera backend and a
// missing input a backend needs, and points each struct's validate() message (its rules
// between keys) at the key it names.
//
// Paths: `${NAME}` expands the environment variable NAME (FLYVO_DATA_DIR falls back to the
// build's data folder); a relative path is then taken relative to the folder of the config
// file, so a config and its calibration can travel together.
//
// Nothing here throws.

#include <cstdint>
#include <map>
#include <string>

#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/pipeline/pipeline.h"

namespace flyvo::app {

enum class Backend { kSynth, kReplay, kV4l2, kAravis };
const char* backendName(Backend backend);

struct CameraSettings {
  Backend backend = Backend::kSynth;
  std::string calibration;  // flyvo camera YAML (resolved path); empty: the backend's own
  double fps = 70.0;
  bool paced = true;   // synth, replay: deliver at the recorded rate
  double speed = 1.0;  // paced: 2 = twice the recorded rate
  int buffer_count = 4;
  // replay
  std::string dataset;
  int first_frame = 0;
  int max_frames = 0;  // 0: all
  // synth
  std::string scenario = "survey";
  std::int64_t seed = 1;
  double duration_s = -1.0;  // < 0: the scenario's own length
  double noise_dn = 0.0;
  bool motion_blur = false;
  int drop_every = 0;
  // v4l2, aravis
  std::string device;  // v4l2 default /dev/video0; aravis default: the first camera
  std::string pixel_format = "gray8";
  double exposure_us = 0.0;  // <= 0: the device's
  double gain_db = -1.0;     // < 0: the device's
};

enum class WorldFrame {
  kFirstCamera,  // VO world = the first camera; the body was level, heading north, at start
  kEnu,          // VO world is gravity-aligned ENU (a depth source or a GNSS-aligned map)
  kNed,
};

struct MavlinkSettings {
  bool enabled = false;
  std::string address = "127.0.0.1";
  int port = 14540;
  std::string bind_address = "0.0.0.0";
  int bind_port = 0;
  int system_id = 1;
  int component_id = 197;  // MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
  bool odometry = true;
  bool vision_position_estimate = false;
  WorldFrame world_frame = WorldFrame::kFirstCamera;
  SE3 T_frd_cam;  // camera to body FRD; default: looking down, image top forward
};

struct OutputSettings {
  std::string trajectory;  // TUM log; empty: none
  std::string perf_csv;    // perf counters at exit; empty: none
  MavlinkSettings mavlink;
};

struct AppConfig {
  std::string path;  // the config file
  CameraSettings camera;
  pipeline::PipelineConfig pipeline;
  OutputSettings outputs;
};

struct LoadOptions {
  // Looked up before the process environment (tests use it to set FLYVO_DATA_DIR).
  std::map<std::string, std::string> env;
};

// Reads, parses and validates. The file must exist and hold a YAML map.
Result<AppConfig> loadConfig(const std::string& path, const LoadOptions& options = {});
// The same from text; `path` names it in messages and its folder anchors relative paths.
Result<AppConfig> parseConfig(const std::string& text, const std::string& path, const LoadOptions& options = {});

// Every effective value (defaults included) as YAML that parseConfig() reads back, with each
// key's range or choices as a comment. Keys of other camera backends are left out.
std::string formatConfig(const AppConfig& config);
// The same for the sections flyvo-replay uses (odometry, relocalisation, tracker, initializer).
std::string formatReplayConfig(const AppConfig& config);

// The default camera mount: optical axis down, image top forward, 3 cm forward of and 5 cm
// below the body origin (the synthetic flights' camera).
SE3 defaultT_frd_cam();

}  // namespace flyvo::app
