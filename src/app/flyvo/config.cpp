#include "config.h"

#include <arpa/inet.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <vector>

#include <Eigen/Geometry>
#include <yaml-cpp/yaml.h>

#include "flyvo/output/mavlink.h"
#include "flyvo/vision/pyramid.h"

#ifndef FLYVO_DEFAULT_DATA_DIR
#define FLYVO_DEFAULT_DATA_DIR ""
#endif

namespace flyvo::app {

namespace fs = std::filesystem;

const char* backendName(Backend backend) {
  switch (backend) {
    case Backend::kSynth: return "synth";
    case Backend::kReplay: return "replay";
    case Backend::kV4l2: return "v4l2";
    case Backend::kAravis: return "aravis";
  }
  return "?";
}

SE3 defaultBodyCam() {
  // Camera x (image right) = body right, camera y (image down) = body backward, z = down.
  Eigen::Matrix3d R_b_c;
  R_b_c << 0.0, -1.0, 0.0,
           1.0, 0.0, 0.0,
           0.0, 0.0, 1.0;
  return SE3(R_b_c, Eigen::Vector3d(0.03, 0.0, 0.05));
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Kind { kInt, kInt64, kDouble, kBool, kString, kChoice, kInputFile, kInputPath, kOutputFile, kAddress, kPose };

unsigned only(Backend b) { return 1u << static_cast<unsigned>(b); }
unsigned only(Backend a, Backend b) { return only(a) | only(b); }

struct Param {
  std::string key;
  Kind kind = Kind::kInt;
  void* target = nullptr;
  double lo = -kInf;
  double hi = kInf;
  std::vector<std::string> choices;
  unsigned backends = 0;  // 0: every backend
  std::string unit;
  bool set = false;
  YAML::Mark mark;
};

// Enum-valued keys are parsed as strings and converted after the walk.
struct Scratch {
  std::string backend = "synth";
  std::string world_frame = "first_camera";
};

const std::vector<std::string> kBackends = {"synth", "replay", "v4l2", "aravis"};
const std::vector<std::string> kWorldFrames = {"first_camera", "enu", "ned"};

class Table {
 public:
  Param& add(std::string key, Kind kind, void* target) {
    Param p;
    p.key = std::move(key);
    p.kind = kind;
    p.target = target;
    params.push_back(std::move(p));
    return params.back();
  }
  Param& ranged(std::string key, Kind kind, void* t, double lo, double hi, std::string unit) {
    Param& p = add(std::move(key), kind, t);
    p.lo = lo;
    p.hi = hi;
    p.unit = std::move(unit);
    return p;
  }
  Param& i(std::string key, int* t, double lo, double hi, std::string unit = "") {
    return ranged(std::move(key), Kind::kInt, t, lo, hi, std::move(unit));
  }
  Param& d(std::string key, double* t, double lo, double hi, std::string unit = "") {
    return ranged(std::move(key), Kind::kDouble, t, lo, hi, std::move(unit));
  }
  // Range checked by the owning struct's validate().
  Param& iv(std::string key, int* t) { return add(std::move(key), Kind::kInt, t); }
  Param& dv(std::string key, double* t, std::string unit = "") {
    return ranged(std::move(key), Kind::kDouble, t, -kInf, kInf, std::move(unit));
  }
  Param& b(std::string key, bool* t) { return add(std::move(key), Kind::kBool, t); }
  Param& choice(std::string key, std::string* t, std::vector<std::string> choices) {
    Param& p = add(std::move(key), Kind::kChoice, t);
    p.choices = std::move(choices);
    return p;
  }

  Param* find(const std::string& key) {
    for (Param& p : params) {
      if (p.key == key) return &p;
    }
    return nullptr;
  }
  bool isSection(const std::string& prefix) const {
    const std::string dotted = prefix + ".";
    for (const Param& p : params) {
      if (p.key.compare(0, dotted.size(), dotted) == 0) return true;
    }
    return false;
  }

  std::vector<Param> params;
};

// The float fields of the tracker's sub-configs are read through a double and narrowed back.
struct FloatShadow {
  float* target;
  double value;
};

// `floats` is a deque so the shadows' addresses stay put as it grows.
Table buildTable(AppConfig& c, Scratch& s, std::deque<FloatShadow>& floats) {
  Table t;
  auto f = [&](std::string key, float* target, double lo, double hi, std::string unit = "") -> Param& {
    floats.push_back({target, static_cast<double>(*target)});
    return t.d(std::move(key), &floats.back().value, lo, hi, std::move(unit));
  };
  CameraSettings& cam = c.camera;
  using B = Backend;
  t.choice("camera.backend", &s.backend, kBackends);
  t.add("camera.calibration", Kind::kInputFile, &cam.calibration);
  t.d("camera.fps", &cam.fps, 1.0, 1000.0, "Hz").backends = only(B::kSynth, B::kV4l2) | only(B::kAravis);
  t.b("camera.paced", &cam.paced).backends = only(B::kSynth, B::kReplay);
  t.d("camera.speed", &cam.speed, 0.01, 100.0, "x recorded rate").backends = only(B::kSynth, B::kReplay);
  t.i("camera.buffer_count", &cam.buffer_count, 2, 64);
  t.add("camera.dataset", Kind::kInputPath, &cam.dataset).backends = only(B::kReplay);
  t.i("camera.first_frame", &cam.first_frame, 0, 1e9).backends = only(B::kReplay);
  t.i("camera.max_frames", &cam.max_frames, 0, 1e9, "0 = all").backends = only(B::kReplay);
  t.choice("camera.scenario", &cam.scenario, {"hover", "survey", "orbit", "aggressive", "revisit"}).backends =
      only(B::kSynth);
  t.ranged("camera.seed", Kind::kInt64, &cam.seed, 0, 4294967295.0, "").backends = only(B::kSynth);
  t.d("camera.duration_s", &cam.duration_s, -1.0, 36000.0, "s, < 0 = the scenario's").backends = only(B::kSynth);
  t.d("camera.noise_dn", &cam.noise_dn, 0.0, 100.0, "grey levels").backends = only(B::kSynth);
  t.b("camera.motion_blur", &cam.motion_blur).backends = only(B::kSynth);
  t.i("camera.drop_every", &cam.drop_every, 0, 1e6, "0 = none").backends = only(B::kSynth);
  t.add("camera.device", Kind::kString, &cam.device).backends = only(B::kV4l2, B::kAravis);
  t.choice("camera.pixel_format", &cam.pixel_format, {"gray8", "gray16", "yuyv", "uyvy"}).backends =
      only(B::kV4l2, B::kAravis);
  t.d("camera.exposure_us", &cam.exposure_us, 0.0, 1e7, "us, 0 = the device's").backends = only(B::kV4l2, B::kAravis);
  t.d("camera.gain_db", &cam.gain_db, -1.0, 100.0, "dB, < 0 = the device's").backends = only(B::kV4l2, B::kAravis);

  pipeline::PipelineConfig& pc = c.pipeline;
  t.i("pipeline.frame_slots", &pc.frame_slots, 2, 64);
  t.i("pipeline.pose_ring", &pc.pose_ring, 2, 65536);
  t.i("pipeline.mapper_slots", &pc.mapper_slots, 1, 16);
  t.b("pipeline.threaded", &pc.threaded);
  t.b("pipeline.lossless", &pc.lossless);
  t.d("pipeline.flush_period_s", &pc.flush_period_s, 0.01, 60.0, "s");

  t.i("odometry.lost_reinit_frames", &pc.odometry.lost_reinit_frames, 0, 1e6, "frames, 0 = never");
  t.i("odometry.lost_reinit_frames_with_reloc", &pc.odometry.lost_reinit_frames_with_reloc, 0, 1e7,
      "frames, 0 = never");
  t.add("relocalisation.vocabulary", Kind::kInputFile, &pc.vocabulary_path);
  t.i("relocalisation.top_k", &pc.relocaliser.top_k, 1, 100);
  t.i("relocalisation.max_keyframes", &pc.relocaliser.max_keyframes, 1, 100000);
  // Off keeps no patches (264 bytes a map point slot, 15.8 MB at 200 keyframes of 300 points)
  // and leaves the relocalised pose on the ORB corners, ~5x less precise.
  t.b("relocalisation.refine_matches", &pc.relocaliser.refine_matches);
  // At least the first PnP stage's inliers, at most the query's corners (RelocaliserConfig).
  t.i("relocalisation.min_inliers", &pc.relocaliser.min_inliers, 12, 1000);

  frontend::TrackerConfig& tc = pc.odometry.tracker;
  t.i("tracker.pyramid_levels", &tc.pyramid_levels, 2, vision::ImagePyramid::kMaxLevels);
  t.i("tracker.min_inliers", &tc.min_inliers, 6, 10000);
  t.i("tracker.min_init_points", &tc.min_init_points, 6, 100000);
  t.i("tracker.max_refined_points", &tc.max_refined_points, 0, 10000);
  t.i("tracker.refine_iterations", &tc.refine_iterations, 0, 100);
  t.d("tracker.keyframe_distance_ratio", &tc.keyframe_distance_ratio, 1e-4, 10.0, "x mean scene depth");
  t.b("tracker.constant_velocity_prior", &tc.constant_velocity_prior);
  t.b("tracker.use_depth_filter", &tc.use_depth_filter);
  t.b("tracker.resample_to_pinhole", &tc.resample_to_pinhole);
  t.b("tracker.use_lens_rim", &tc.use_lens_rim);
  t.i("tracker.max_converged_per_frame", &tc.max_converged_per_frame, 0, 100000);
  t.i("tracker.max_features", &tc.reproject.max_features, 10, 10000);
  t.i("tracker.max_corners", &tc.detector.max_corners, 10, 10000);
  t.i("tracker.align.max_level", &tc.align.max_level, 0, vision::ImagePyramid::kMaxLevels - 1);
  t.i("tracker.align.min_level", &tc.align.min_level, 0, vision::ImagePyramid::kMaxLevels - 1);
  t.i("tracker.align.max_iterations", &tc.align.max_iterations, 1, 1000);
  t.i("tracker.align.max_points", &tc.align.max_points, 10, 100000);
  f("tracker.align.robust_scale", &tc.align.robust_scale, 0.1, 100.0);
  f("tracker.align.min_robust_c", &tc.align.min_robust_c, 0.0, 255.0, "grey levels");
  t.i("tracker.reproject.cell_px", &tc.reproject.cell_px, 4, 1000, "px");
  t.i("tracker.reproject.max_candidates_per_cell", &tc.reproject.max_candidates_per_cell, 1, 100);
  t.i("tracker.reproject.border_px", &tc.reproject.border_px, 4, 1000, "px");
  f("tracker.reproject.max_align_rms", &tc.reproject.max_align_rms, 0.1, 255.0, "grey levels");
  f("tracker.reproject.min_gain", &tc.reproject.min_gain, 0.01, 1.0);
  f("tracker.reproject.max_gain", &tc.reproject.max_gain, 1.0, 100.0);
  t.i("tracker.reproject.max_failures", &tc.reproject.max_failures, 1, 100000);
  t.i("tracker.pose.iterations", &tc.pose.iterations, 1, 1000);
  t.d("tracker.pose.huber_px", &tc.pose.huber_px, 0.01, 100.0, "px");
  t.d("tracker.pose.outlier_px", &tc.pose.outlier_px, 0.01, 100.0, "px");
  t.i("tracker.detector.cell_px", &tc.detector.cell_px, 4, 1000, "px");
  t.i("tracker.detector.threshold", &tc.detector.threshold, 1, 254, "grey levels");
  t.i("tracker.detector.levels", &tc.detector.levels, 1, vision::ImagePyramid::kMaxLevels);
  f("tracker.detector.min_score", &tc.detector.min_score, 0.0, 1e6);
  t.i("tracker.map.max_keyframes", &tc.map.max_keyframes, 2, 10000);
  t.i("tracker.map.max_points", &tc.map.max_points, 10, 10000000);
  t.i("tracker.map.max_points_per_keyframe", &tc.map.max_points_per_keyframe, 10, 100000);
  mapping::DepthFilterConfig& df = tc.depth_filter;
  t.iv("tracker.depth_filter.capacity", &df.capacity);
  t.iv("tracker.depth_filter.max_search_level", &df.max_search_level);
  t.dv("tracker.depth_filter.pixel_noise", &df.pixel_noise, "px");
  t.dv("tracker.depth_filter.convergence_ratio", &df.convergence_ratio);
  t.dv("tracker.depth_filter.min_converged_inlier_ratio", &df.min_converged_inlier_ratio);
  t.dv("tracker.depth_filter.min_inlier_ratio", &df.min_inlier_ratio);
  t.dv("tracker.depth_filter.zmssd_threshold_per_pixel", &df.zmssd_threshold_per_pixel);
  t.dv("tracker.depth_filter.epipolar_step_px", &df.epipolar_step_px, "px");
  t.dv("tracker.depth_filter.max_epipolar_length_px", &df.max_epipolar_length_px, "px");
  t.dv("tracker.depth_filter.min_baseline_ratio", &df.min_baseline_ratio);

  initializer::InitializerConfig& ic = pc.odometry.initializer;
  t.iv("initializer.fast_threshold", &ic.fast_threshold).unit = "grey levels";
  t.iv("initializer.cell_px", &ic.cell_px).unit = "px";
  t.iv("initializer.max_corners", &ic.max_corners);
  t.iv("initializer.border_px", &ic.border_px).unit = "px";
  t.iv("initializer.klt_window_px", &ic.klt_window_px).unit = "px";
  t.iv("initializer.klt_levels", &ic.klt_levels);
  t.iv("initializer.klt_iterations", &ic.klt_iterations);
  t.dv("initializer.klt_forward_backward_px", &ic.klt_forward_backward_px, "px");
  t.iv("initializer.min_tracks", &ic.min_tracks);
  t.dv("initializer.min_median_disparity_px", &ic.min_median_disparity_px, "px");
  t.dv("initializer.ransac_threshold_px", &ic.ransac_threshold_px, "px");
  t.dv("initializer.ransac_confidence", &ic.ransac_confidence);
  t.iv("initializer.ransac_iterations", &ic.ransac_iterations);
  t.dv("initializer.homography_ratio", &ic.homography_ratio);
  t.b("initializer.prefer_facing_plane", &ic.prefer_facing_plane);
  t.iv("initializer.min_inliers", &ic.min_inliers);
  t.dv("initializer.min_good_ratio", &ic.min_good_ratio);
  t.dv("initializer.min_median_parallax_deg", &ic.min_median_parallax_deg, "deg");
  t.dv("initializer.restart_disparity_factor", &ic.restart_disparity_factor);
  t.dv("initializer.height_above_ground_m", &ic.height_above_ground_m, "m, 0 = unknown");
  t.dv("initializer.map_median_depth", &ic.map_median_depth);

  const std::pair<const char*, pipeline::ThreadSettings*> threads[] = {
      {"camera", &pc.camera_thread}, {"tracker", &pc.tracker_thread},
      {"mapper", &pc.mapper_thread}, {"output", &pc.output_thread}};
  for (const auto& [name, ts] : threads) {
    t.i(std::string("threads.") + name + ".fifo_priority", &ts->fifo_priority, 0, 99, "0 = default scheduler");
    t.i(std::string("threads.") + name + ".cpu", &ts->cpu, -1, 1023, "-1 = any");
  }

  OutputSettings& o = c.outputs;
  t.add("outputs.trajectory", Kind::kOutputFile, &o.trajectory);
  t.add("outputs.perf_csv", Kind::kOutputFile, &o.perf_csv);
  MavlinkSettings& m = o.mavlink;
  t.b("outputs.mavlink.enabled", &m.enabled);
  t.add("outputs.mavlink.address", Kind::kAddress, &m.address);
  t.i("outputs.mavlink.port", &m.port, 1, 65535);
  t.add("outputs.mavlink.bind_address", Kind::kAddress, &m.bind_address);
  t.i("outputs.mavlink.bind_port", &m.bind_port, 0, 65535, "0 = any");
  t.i("outputs.mavlink.system_id", &m.system_id, 1, 255);
  t.i("outputs.mavlink.component_id", &m.component_id, 1, 255);
  t.b("outputs.mavlink.odometry", &m.odometry);
  t.b("outputs.mavlink.vision_position_estimate", &m.vision_position_estimate);
  t.choice("outputs.mavlink.world_frame", &s.world_frame, kWorldFrames);
  t.add("outputs.mavlink.T_body_cam", Kind::kPose, &m.T_body_cam);
  return t;
}

// ---- errors --------------------------------------------------------------------------------

std::string at(const std::string& path, const YAML::Mark& mark) {
  if (mark.is_null()) return path;
  return path + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
}

Status error(const std::string& path, const YAML::Mark& mark, const std::string& key, const std::string& what) {
  return Status(Errc::kInvalid, at(path, mark) + ": " + key + ": " + what);
}

std::string fmtNum(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string rangeText(const Param& p) {
  if (!std::isfinite(p.lo) && !std::isfinite(p.hi)) return "";
  return "[" + fmtNum(p.lo) + ", " + fmtNum(p.hi) + "]";
}

std::string nodeKind(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Null: return "nothing";
    default: return n.Tag() == "!" ? "the string \"" + n.Scalar() + "\"" : "'" + n.Scalar() + "'";
  }
}

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string suggestion(const Table& t, const std::string& key) {
  std::string best;
  std::size_t best_d = std::max<std::size_t>(2, key.size() / 4) + 1;
  for (const Param& p : t.params) {
    const std::size_t d = editDistance(key, p.key);
    if (d < best_d) {
      best_d = d;
      best = p.key;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

// ---- values --------------------------------------------------------------------------------

class Parser {
 public:
  Parser(Table& table, std::string path, const LoadOptions& options)
      : table_(table), path_(std::move(path)), options_(options) {
    base_dir_ = fs::path(path_).parent_path();
    if (base_dir_.empty()) base_dir_ = ".";
  }

  Status walk(const YAML::Node& node, const std::string& prefix) {
    if (!node.IsMap()) {
      return error(path_, node.Mark(), prefix.empty() ? "(top level)" : prefix,
                   "expected a map of keys, got " + nodeKind(node));
    }
    for (const auto& kv : node) {
      const std::string name = kv.first.Scalar();
      const std::string key = prefix.empty() ? name : prefix + "." + name;
      if (Param* p = table_.find(key)) {
        if (Status s = parseValue(kv.second, *p); !s) return s;
        p->set = true;
        p->mark = kv.first.Mark();
      } else if (table_.isSection(key)) {
        if (Status s = walk(kv.second, key); !s) return s;
      } else {
        return error(path_, kv.first.Mark(), key, "unknown key" + suggestion(table_, key));
      }
    }
    return Status::ok();
  }

 private:
  Status expect(const YAML::Node& n, const Param& p, const std::string& what) const {
    std::string range = rangeText(p);
    return error(path_, n.Mark(), p.key, "expected " + what + (range.empty() ? "" : " in " + range) + ", got " +
                                             nodeKind(n));
  }

  // A plain (unquoted) scalar, as numbers and booleans must be.
  static bool plainScalar(const YAML::Node& n) { return n.IsScalar() && n.Tag() != "!"; }

  Status parseNumber(const YAML::Node& n, const Param& p, bool integer, double* out) const {
    const char* what = integer ? "an integer" : "a number";
    if (!plainScalar(n)) return expect(n, p, what);
    const std::string& text = n.Scalar();
    double v = 0.0;
    if (integer) {
      long long i = 0;
      const auto r = std::from_chars(text.data(), text.data() + text.size(), i);
      if (r.ec != std::errc() || r.ptr != text.data() + text.size()) return expect(n, p, what);
      v = static_cast<double>(i);
    } else {
      char* end = nullptr;
      v = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) return expect(n, p, what);
    }
    if (v < p.lo || v > p.hi) {
      return error(path_, n.Mark(), p.key,
                   text + " is out of range: expected " + what + " in " + rangeText(p) +
                       (p.unit.empty() ? "" : " (" + p.unit + ")"));
    }
    *out = v;
    return Status::ok();
  }

  Status parseString(const YAML::Node& n, const Param& p, std::string* out) const {
    if (!n.IsScalar()) return expect(n, p, "a string");
    *out = n.Scalar();
    return Status::ok();
  }

  // ${NAME} from the options, the environment, or (FLYVO_DATA_DIR) the build's data folder.
  Status expand(const YAML::Node& n, const Param& p, const std::string& in, std::string* out) const {
    out->clear();
    std::size_t i = 0;
    while (i < in.size()) {
      const std::size_t open = in.find("${", i);
      if (open == std::string::npos) {
        out->append(in, i, std::string::npos);
        break;
      }
      const std::size_t close = in.find('}', open);
      if (close == std::string::npos) return error(path_, n.Mark(), p.key, "'${' without a closing '}' in '" + in + "'");
      out->append(in, i, open - i);
      const std::string name = in.substr(open + 2, close - open - 2);
      const char* value = nullptr;
      if (auto it = options_.env.find(name); it != options_.env.end()) {
        value = it->second.c_str();
      } else if (const char* e = std::getenv(name.c_str()); e != nullptr && *e != '\0') {
        value = e;
      } else if (name == "FLYVO_DATA_DIR" && *FLYVO_DEFAULT_DATA_DIR != '\0') {
        value = FLYVO_DEFAULT_DATA_DIR;
      }
      if (value == nullptr) {
        return error(path_, n.Mark(), p.key, "environment variable " + name + " (in '" + in + "') is not set");
      }
      out->append(value);
      i = close + 1;
    }
    return Status::ok();
  }

  Status parsePath(const YAML::Node& n, const Param& p, std::string* out) const {
    std::string raw, expanded;
    if (Status s = parseString(n, p, &raw); !s) return s;
    if (raw.empty()) {
      out->clear();
      return Status::ok();
    }
    if (Status s = expand(n, p, raw, &expanded); !s) return s;
    fs::path resolved(expanded);
    if (resolved.is_relative()) resolved = base_dir_ / resolved;
    resolved = resolved.lexically_normal();
    *out = resolved.string();
    std::error_code ec;
    const std::string shown = "'" + raw + "'" + (raw == *out ? "" : " (" + *out + ")");
    switch (p.kind) {
      case Kind::kInputFile:
        if (!fs::is_regular_file(resolved, ec)) return error(path_, n.Mark(), p.key, "file " + shown + " not found");
        break;
      case Kind::kInputPath:
        if (!fs::exists(resolved, ec)) return error(path_, n.Mark(), p.key, "path " + shown + " not found");
        break;
      default: {  // an output file: its folder must exist
        const fs::path dir = resolved.parent_path();
        if (fs::is_directory(resolved, ec)) {
          return error(path_, n.Mark(), p.key, shown + " is a folder, expected a file name");
        }
        if (!dir.empty() && !fs::is_directory(dir, ec)) {
          return error(path_, n.Mark(), p.key, "folder '" + dir.string() + "' for " + shown + " does not exist");
        }
      }
    }
    return Status::ok();
  }

  Status numberList(const YAML::Node& n, const Param& p, const std::string& key, std::size_t count,
                    double* out) const {
    if (!n.IsSequence() || n.size() != count) {
      return error(path_, n.Mark(), key, "expected a list of " + std::to_string(count) + " numbers, got " + nodeKind(n));
    }
    Param item = p;
    item.key = key;
    item.lo = -kInf;
    item.hi = kInf;
    for (std::size_t k = 0; k < count; ++k) {
      if (Status s = parseNumber(n[k], item, false, &out[k]); !s) return s;
    }
    return Status::ok();
  }

  // 16 numbers (row-major 4x4) or {translation: [x, y, z], rpy_deg: [roll, pitch, yaw]}.
  Status parsePose(const YAML::Node& n, const Param& p, SE3* out) const {
    if (n.IsSequence()) {
      double v[16];
      if (Status s = numberList(n, p, p.key, 16, v); !s) return s;
      Eigen::Matrix4d T;
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) T(r, c) = v[4 * r + c];
      }
      const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
      const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
      if (orth > 1e-6 || R.determinant() < 0.0 || (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12) {
        return error(path_, n.Mark(), p.key,
                     "expected a rigid transform (rotation block orthonormal to 1e-6, last row 0 0 0 1)");
      }
      *out = SE3(T);
      return Status::ok();
    }
    if (!n.IsMap()) {
      return error(path_, n.Mark(), p.key,
                   "expected 16 numbers (row-major 4x4) or {translation: [x, y, z], rpy_deg: [r, p, y]}, got " +
                       nodeKind(n));
    }
    double t[3] = {0, 0, 0}, rpy[3] = {0, 0, 0};
    for (const auto& kv : n) {
      const std::string name = kv.first.Scalar();
      const std::string key = p.key + "." + name;
      if (name == "translation") {
        if (Status s = numberList(kv.second, p, key, 3, t); !s) return s;
      } else if (name == "rpy_deg") {
        if (Status s = numberList(kv.second, p, key, 3, rpy); !s) return s;
      } else {
        return error(path_, kv.first.Mark(), key, "unknown key (expected translation or rpy_deg)");
      }
    }
    constexpr double kDeg = 3.14159265358979323846 / 180.0;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(rpy[2] * kDeg, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(rpy[1] * kDeg, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rpy[0] * kDeg, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    *out = SE3(R, Eigen::Vector3d(t[0], t[1], t[2]));
    return Status::ok();
  }

  Status parseValue(const YAML::Node& n, Param& p) const {
    if (n.IsNull() && p.kind != Kind::kString) {
      return error(path_, n.Mark(), p.key, "has no value");
    }
    double v = 0.0;
    switch (p.kind) {
      case Kind::kInt:
        if (Status s = parseNumber(n, p, true, &v); !s) return s;
        *static_cast<int*>(p.target) = static_cast<int>(v);
        return Status::ok();
      case Kind::kInt64:
        if (Status s = parseNumber(n, p, true, &v); !s) return s;
        *static_cast<std::int64_t*>(p.target) = static_cast<std::int64_t>(v);
        return Status::ok();
      case Kind::kDouble:
        if (Status s = parseNumber(n, p, false, &v); !s) return s;
        *static_cast<double*>(p.target) = v;
        return Status::ok();
      case Kind::kBool: {
        if (!plainScalar(n)) return expect(n, p, "true or false");
        std::string text = n.Scalar();
        std::transform(text.begin(), text.end(), text.begin(), [](unsigned char ch) { return std::tolower(ch); });
        bool* b = static_cast<bool*>(p.target);
        if (text == "true" || text == "yes" || text == "on") {
          *b = true;
        } else if (text == "false" || text == "no" || text == "off") {
          *b = false;
        } else {
          return expect(n, p, "true or false");
        }
        return Status::ok();
      }
      case Kind::kString:
        if (n.IsNull()) {
          static_cast<std::string*>(p.target)->clear();
          return Status::ok();
        }
        return parseString(n, p, static_cast<std::string*>(p.target));
      case Kind::kChoice: {
        std::string text;
        if (Status s = parseString(n, p, &text); !s) return s;
        if (std::find(p.choices.begin(), p.choices.end(), text) == p.choices.end()) {
          std::string list;
          for (const std::string& c : p.choices) list += (list.empty() ? "" : ", ") + c;
          return error(path_, n.Mark(), p.key, "unknown value '" + text + "': expected one of " + list);
        }
        *static_cast<std::string*>(p.target) = text;
        return Status::ok();
      }
      case Kind::kInputFile:
      case Kind::kInputPath:
      case Kind::kOutputFile:
        return parsePath(n, p, static_cast<std::string*>(p.target));
      case Kind::kAddress: {
        std::string text;
        if (Status s = parseString(n, p, &text); !s) return s;
        in_addr a{};
        if (::inet_pton(AF_INET, text.c_str(), &a) != 1) {
          return error(path_, n.Mark(), p.key, "'" + text + "' is not an IPv4 address (expected a.b.c.d)");
        }
        *static_cast<std::string*>(p.target) = text;
        return Status::ok();
      }
      case Kind::kPose:
        return parsePose(n, p, static_cast<SE3*>(p.target));
    }
    return Status::ok();
  }

  Table& table_;
  std::string path_;
  const LoadOptions& options_;
  fs::path base_dir_;
};

// A struct's validate() names its field ("TrackerConfig.min_inliers = 3, ...", "initializer
// config: cell_px ..."): find the key it means, so the message can point at its line.
Status keyed(const Status& s, Table& t, const std::string& path, const std::string& msg_prefix,
             const std::string& key_prefix) {
  if (s) return s;
  const std::string& m = s.message();
  const std::size_t pos = m.find(msg_prefix);
  if (pos != std::string::npos) {
    std::size_t end = pos + msg_prefix.size();
    while (end < m.size() && (std::isalnum(static_cast<unsigned char>(m[end])) || m[end] == '_' || m[end] == '.')) ++end;
    const std::string key = key_prefix + m.substr(pos + msg_prefix.size(), end - pos - msg_prefix.size());
    if (const Param* p = t.find(key)) {
      return Status(Errc::kInvalid, at(path, p->set ? p->mark : YAML::Mark::null_mark()) + ": " + key + ": " + m +
                                        (p->set ? "" : " (the default; set " + key + ")"));
    }
  }
  return Status(Errc::kInvalid, path + ": " + m);
}

Status finish(AppConfig& c, Table& t, const Scratch& s, const std::string& path) {
  const auto idx = std::find(kBackends.begin(), kBackends.end(), s.backend) - kBackends.begin();
  c.camera.backend = static_cast<Backend>(idx);
  c.outputs.mavlink.world_frame =
      static_cast<WorldFrame>(std::find(kWorldFrames.begin(), kWorldFrames.end(), s.world_frame) - kWorldFrames.begin());
  const Backend backend = c.camera.backend;
  for (const Param& p : t.params) {
    if (p.set && p.backends != 0 && (p.backends & only(backend)) == 0) {
      std::string list;
      for (std::size_t b = 0; b < kBackends.size(); ++b) {
        if (p.backends & (1u << b)) list += (list.empty() ? "" : " or ") + kBackends[b];
      }
      return error(path, p.mark, p.key,
                   "only used by camera.backend " + list + ", but camera.backend is " + backendName(backend));
    }
  }
  if (backend == Backend::kReplay && c.camera.dataset.empty()) {
    return Status(Errc::kInvalid, path + ": camera.dataset: required for camera.backend replay (a dataset folder)");
  }
  if ((backend == Backend::kV4l2 || backend == Backend::kAravis) && c.camera.calibration.empty()) {
    return Status(Errc::kInvalid, path + ": camera.calibration: required for camera.backend " +
                                      backendName(backend) + " (a flyvo camera YAML)");
  }
  if (backend == Backend::kV4l2 && c.camera.device.empty()) c.camera.device = "/dev/video0";
  frontend::TrackerConfig& tc = c.pipeline.odometry.tracker;
  if (Status st = keyed(tc.validate(), t, path, "TrackerConfig.", "tracker."); !st) return st;
  if (Status st = keyed(tc.depth_filter.validate(), t, path, "depth filter config: ", "tracker.depth_filter."); !st) {
    return st;
  }
  if (Status st = keyed(c.pipeline.odometry.initializer.validate(), t, path, "initializer config: ", "initializer.");
      !st) {
    return st;
  }
  if (Status st = keyed(c.pipeline.odometry.validate(), t, path, "OdometryConfig.", "odometry."); !st) return st;
  if (Status st = keyed(c.pipeline.validate(), t, path, "pipeline.", "pipeline."); !st) return st;
  if (tc.align.min_level > tc.align.max_level) {
    const Param* p = t.find("tracker.align.min_level");
    return error(path, p->mark, p->key, "must not be above tracker.align.max_level = " +
                                            std::to_string(tc.align.max_level));
  }
  return Status::ok();
}

Result<AppConfig> parseInto(const YAML::Node& root, const std::string& path, const LoadOptions& options) {
  AppConfig c;
  c.path = path;
  c.outputs.mavlink.T_body_cam = defaultBodyCam();
  Scratch s;
  std::deque<FloatShadow> floats;
  Table t = buildTable(c, s, floats);
  if (root.IsNull()) return Status(Errc::kInvalid, path + ": empty configuration (expected a YAML map)");
  Parser parser(t, path, options);
  if (Status st = parser.walk(root, ""); !st) return st;
  for (const FloatShadow& f : floats) *f.target = static_cast<float>(f.value);
  if (Status st = finish(c, t, s, path); !st) return st;
  return c;
}

// ---- printing -----------------------------------------------------------------------------

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

std::string valueText(const Param& p) {
  switch (p.kind) {
    case Kind::kInt: return std::to_string(*static_cast<const int*>(p.target));
    case Kind::kInt64: return std::to_string(*static_cast<const std::int64_t*>(p.target));
    case Kind::kDouble: {
      const double v = *static_cast<const double*>(p.target);
      return fmtNum(v);
    }
    case Kind::kBool: return *static_cast<const bool*>(p.target) ? "true" : "false";
    case Kind::kPose: {
      const SE3& T = *static_cast<const SE3*>(p.target);
      const Eigen::Vector3d rpy = output::mavlink::eulerZyx(T.rotationMatrix()) * (180.0 / 3.14159265358979323846);
      const Eigen::Vector3d& tr = T.translation();
      // 12 digits: the angles went through a rotation matrix, so print what reads back stably.
      auto g = [](double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.12g", std::abs(v) < 1e-12 ? 0.0 : v);
        return std::string(buf);
      };
      return "{translation: [" + g(tr.x()) + ", " + g(tr.y()) + ", " + g(tr.z()) + "], rpy_deg: [" + g(rpy.x()) +
             ", " + g(rpy.y()) + ", " + g(rpy.z()) + "]}";
    }
    default: return quoted(*static_cast<const std::string*>(p.target));
  }
}

std::string commentText(const Param& p) {
  std::string c;
  if (p.kind == Kind::kChoice) {
    for (const std::string& ch : p.choices) c += (c.empty() ? "one of " : ", ") + ch;
  } else {
    c = rangeText(p);
  }
  if (!p.unit.empty()) c += (c.empty() ? "" : " ") + p.unit;
  return c.empty() ? "" : "  # " + c;
}

}  // namespace

Result<AppConfig> parseConfig(const std::string& text, const std::string& path, const LoadOptions& options) {
  try {
    const YAML::Node root = YAML::Load(text);
    return parseInto(root, path, options);
  } catch (const YAML::Exception& e) {
    return Status(Errc::kCorrupt, at(path, e.mark) + ": not valid YAML: " + e.msg);
  } catch (const std::exception& e) {
    return Status(Errc::kCorrupt, path + ": " + e.what());
  }
}

Result<AppConfig> loadConfig(const std::string& path, const LoadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(Errc::kNotFound, path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseConfig(ss.str(), path, options);
}

std::string formatConfig(const AppConfig& config) {
  AppConfig c = config;
  Scratch s;
  s.backend = backendName(c.camera.backend);
  s.world_frame = kWorldFrames[static_cast<std::size_t>(c.outputs.mavlink.world_frame)];
  std::deque<FloatShadow> floats;
  Table t = buildTable(c, s, floats);
  std::string out = "# flyvo effective configuration (" + config.path + ")\n";
  std::vector<std::string> open;  // section path currently open
  for (const Param& p : t.params) {
    if (p.backends != 0 && (p.backends & only(c.camera.backend)) == 0) continue;
    std::vector<std::string> parts;
    std::stringstream ks(p.key);
    for (std::string part; std::getline(ks, part, '.');) parts.push_back(part);
    const std::size_t depth = parts.size() - 1;
    std::size_t common = 0;
    while (common < open.size() && common < depth && open[common] == parts[common]) ++common;
    open.resize(common);
    for (std::size_t k = common; k < depth; ++k) {
      out += std::string(2 * k, ' ') + parts[k] + ":\n";
      open.push_back(parts[k]);
    }
    out += std::string(2 * depth, ' ') + parts.back() + ": " + valueText(p) + commentText(p) + "\n";
  }
  return out;
}

}  // namespace flyvo::app
