// flyvo-replay: runs the tracker over a recorded dataset, single-threaded and free-running,
// writes the trajectory and, with ground truth, scores it.
//
// Distorted cameras are handled inside the tracker (it tracks on the raw image, or with
// resample_to_pinhole 1 resamples to a pinhole image); the app hands it the dataset's frames and
// calibration as they are.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/eval/eval.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/hal/replay/replay_camera.h"
#include "flyvo/odometry/odometry.h"
#include "flyvo/io/trajectory_io.h"
#include "flyvo/reloc/map_relocaliser.h"

namespace fs = std::filesystem;

namespace {

constexpr const char* kUsage =
    "usage: flyvo-replay --dataset DIR --out OUT [options]\n"
    "  --dataset DIR          EuRoC/ASL, TUM, KITTI, UZH-VAMR folder or an image list\n"
    "  --out OUT              output folder (created): trajectory.tum, metrics.json, errors.csv,\n"
    "                         trajectory.png\n"
    "  --groundtruth FILE     ground truth overriding the dataset's\n"
    "  --config F             tracker settings, one 'key value' per line ('#' comments):\n"
    "                         pyramid_levels, min_inliers, min_init_points, max_refined_points,\n"
    "                         refine_iterations, keyframe_distance_ratio, constant_velocity_prior,\n"
    "                         lost_reinit_frames,\n"
    "                         max_features, max_corners, use_depth_filter, resample_to_pinhole,\n"
    "                         use_lens_rim\n"
    "  --max-frames N         stop after N frames (default: all)\n"
    "  --vocabulary FILE      BoW vocabulary for relocalisation after a loss (default: the shipped\n"
    "                         data/vocab/flyvo_terrain_k10l5.bin); 'none' turns relocalisation off\n"
    "  --blackout T:D[,T:D]   kidnap trials: frames from T to T+D seconds after the first frame are\n"
    "                         replaced by black ones; each recovery is written to relocalisations.csv\n"
    "  --depth-source S       none (default: monocular; the two-view initialiser builds the\n"
    "                         first map) or groundtruth (map points from mav0/depth0, which\n"
    "                         is NOT monocular VO)\n"
    "  --verbose              one line per frame on stderr (state, matches, inliers, alignment)\n";

int fail(const std::string& message) {
  std::fprintf(stderr, "flyvo-replay: %s\n", message.c_str());
  return 2;
}

std::int64_t nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

flyvo::Status parseConfigFile(const std::string& path, flyvo::odometry::OdometryConfig* odometry) {
  flyvo::frontend::TrackerConfig* config = &odometry->tracker;
  std::ifstream in(path);
  if (!in) return {flyvo::Errc::kNotFound, path + ": cannot open config file"};
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string key, value, extra;
    if (!(ls >> key)) continue;
    const std::string where = path + ":" + std::to_string(line_no) + ": key '" + key + "'";
    if (!(ls >> value) || (ls >> extra)) return {flyvo::Errc::kInvalid, where + ": expected exactly one value"};
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0' || !std::isfinite(v)) {
      return {flyvo::Errc::kInvalid, where + ": '" + value + "' is not a number"};
    }
    const bool is_int = v == std::floor(v) && std::abs(v) < 1e9;
    auto setInt = [&](int* field) -> flyvo::Status {
      if (!is_int) return {flyvo::Errc::kInvalid, where + ": '" + value + "' is not an integer"};
      *field = static_cast<int>(v);
      return flyvo::Status::ok();
    };
    flyvo::Status s = flyvo::Status::ok();
    if (key == "pyramid_levels") s = setInt(&config->pyramid_levels);
    else if (key == "min_inliers") s = setInt(&config->min_inliers);
    else if (key == "min_init_points") s = setInt(&config->min_init_points);
    else if (key == "max_refined_points") s = setInt(&config->max_refined_points);
    else if (key == "refine_iterations") s = setInt(&config->refine_iterations);
    else if (key == "max_features") s = setInt(&config->reproject.max_features);
    else if (key == "max_corners") s = setInt(&config->detector.max_corners);
    else if (key == "lost_reinit_frames") s = setInt(&odometry->lost_reinit_frames);
    else if (key == "keyframe_distance_ratio") config->keyframe_distance_ratio = v;
    else if (key == "use_depth_filter") {
      if (v != 0.0 && v != 1.0) return {flyvo::Errc::kInvalid, where + ": expected 0 or 1"};
      config->use_depth_filter = v != 0.0;
    }
    else if (key == "resample_to_pinhole") {
      if (v != 0.0 && v != 1.0) return {flyvo::Errc::kInvalid, where + ": expected 0 or 1"};
      config->resample_to_pinhole = v != 0.0;
    }
    else if (key == "use_lens_rim") {
      if (v != 0.0 && v != 1.0) return {flyvo::Errc::kInvalid, where + ": expected 0 or 1"};
      config->use_lens_rim = v != 0.0;
    }
    else if (key == "constant_velocity_prior") {
      if (v != 0.0 && v != 1.0) return {flyvo::Errc::kInvalid, where + ": expected 0 or 1"};
      config->constant_velocity_prior = v != 0.0;
    } else {
      return {flyvo::Errc::kInvalid, where + ": unknown key"};
    }
    if (!s) return s;
  }
  if (flyvo::Status s = odometry->validate(); !s) return {s.code(), path + ": " + s.message()};
  return flyvo::Status::ok();
}

// Ground-truth z-depth from the synthetic renderer's mav0/depth0 (16-bit PNG, mm, 0 = none).
// The map of a frame is decoded on first use (initialisation and keyframes only); the time
// spent decoding is kept so it can be taken out of the tracking time.
class GroundTruthDepthSource final : public flyvo::frontend::DepthSource {
 public:
  flyvo::Status open(const std::string& dataset_root, const flyvo::CameraModel& cam) {
    cam_ = cam;
    dir_ = fs::path(dataset_root) / "mav0" / "depth0";
    const fs::path csv = dir_ / "data.csv";
    std::ifstream in(csv);
    if (!in) {
      return {flyvo::Errc::kNotFound, csv.string() +
                                          ": no depth maps (--depth-source groundtruth needs a synthetic render "
                                          "made with flyvo-synth --depth)"};
    }
    std::string line;
    int line_no = 0;
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty() || line[0] == '#') continue;
      const auto comma = line.find(',');
      char* end = nullptr;
      const long long t = std::strtoll(line.c_str(), &end, 10);
      if (comma == std::string::npos || end != line.c_str() + comma || comma + 1 >= line.size()) {
        return {flyvo::Errc::kCorrupt, csv.string() + ":" + std::to_string(line_no) +
                                           ": expected '<timestamp ns>,<file name>'"};
      }
      entries_.emplace_back(static_cast<std::int64_t>(t), line.substr(comma + 1));
    }
    if (entries_.empty()) return {flyvo::Errc::kCorrupt, csv.string() + ": lists no depth maps"};
    std::sort(entries_.begin(), entries_.end());
    return flyvo::Status::ok();
  }

  bool depthAt(std::int64_t t_ns, const Eigen::Vector2f& px, double* depth_m) const override {
    if (t_ns != loaded_t_ns_ && !load(t_ns)) return false;
    const int u = static_cast<int>(std::lround(px.x()));
    const int v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= depth_.cols || v >= depth_.rows) return false;
    const std::uint16_t mm = depth_.at<std::uint16_t>(v, u);
    if (mm == 0) return false;
    *depth_m = 1e-3 * mm;
    return true;
  }

  std::int64_t takeLoadNs() const { return std::exchange(load_ns_, 0); }
  const std::string& lastError() const { return error_; }

 private:
  bool load(std::int64_t t_ns) const {
    const std::int64_t t0 = nowNs();
    loaded_t_ns_ = t_ns;
    depth_.release();
    auto it = std::lower_bound(entries_.begin(), entries_.end(), std::make_pair(t_ns, std::string()));
    bool ok = false;
    if (it == entries_.end() || it->first != t_ns) {
      error_ = (dir_ / "data.csv").string() + ": no depth map at t = " + std::to_string(t_ns) + " ns";
    } else {
      const fs::path file = dir_ / "data" / it->second;
      depth_ = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
      if (depth_.empty() || depth_.type() != CV_16UC1 || depth_.cols != cam_.width || depth_.rows != cam_.height) {
        error_ = file.string() + ": not a 16-bit depth map of the camera size";
        depth_.release();
      } else {
        ok = true;
      }
    }
    load_ns_ += nowNs() - t0;
    return ok;
  }

  flyvo::CameraModel cam_;
  fs::path dir_;
  std::vector<std::pair<std::int64_t, std::string>> entries_;
  mutable std::int64_t loaded_t_ns_ = -1;
  mutable cv::Mat depth_;
  mutable std::int64_t load_ns_ = 0;
  mutable std::string error_;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

struct Blackout {
  double t0_s = 0.0;
  double duration_s = 0.0;
};

flyvo::Status parseBlackouts(const std::string& text, std::vector<Blackout>* out) {
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    Blackout b;
    char colon = 0;
    std::istringstream is(item);
    if (!(is >> b.t0_s >> colon >> b.duration_s) || colon != ':' || !(is >> std::ws).eof() || b.t0_s < 0.0 ||
        !(b.duration_s > 0.0)) {
      return {flyvo::Errc::kInvalid, "'" + item + "': expected START:DURATION in seconds (START >= 0, DURATION > 0)"};
    }
    out->push_back(b);
  }
  if (out->empty()) return {flyvo::Errc::kInvalid, "no intervals in '" + text + "'"};
  return flyvo::Status::ok();
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out + "\"";
}

// Adds the replay's keys to what eval wrote (or writes them alone); eval's "frames" (estimate
// poses) is renamed "estimate_poses" so "frames" means frames replayed.
flyvo::Status writeMergedJson(const std::string& path, const std::vector<std::pair<std::string, std::string>>& keys,
                              bool have_eval) {
  std::string body;
  if (have_eval) {
    std::ifstream in(path);
    if (!in) return {flyvo::Errc::kIo, path + ": cannot read back eval's metrics"};
    std::stringstream ss;
    ss << in.rdbuf();
    body = ss.str();
    const auto close = body.rfind('}');
    if (close == std::string::npos) return {flyvo::Errc::kCorrupt, path + ": eval's metrics are not a JSON object"};
    body.resize(close);
    while (!body.empty() && (body.back() == '\n' || body.back() == ' ')) body.pop_back();
    const std::string eval_frames = "\"frames\":";
    const auto pos = body.find(eval_frames);
    if (pos != std::string::npos) body.replace(pos, eval_frames.size(), "\"estimate_poses\":");
  } else {
    body = "{";
  }
  bool first = !have_eval;
  for (const auto& [k, v] : keys) {
    body += first ? "\n" : ",\n";
    first = false;
    body += "  " + jsonString(k) + ": " + v;
  }
  body += "\n}\n";
  std::ofstream out(path, std::ios::trunc);
  if (!out) return {flyvo::Errc::kIo, path + ": cannot open for writing"};
  out << body;
  if (!out) return {flyvo::Errc::kIo, path + ": write failed"};
  return flyvo::Status::ok();
}

}  // namespace

int main(int argc, char** argv) {
  std::string dataset_path, out_dir, groundtruth, config_path, depth_source = "none";
  std::string vocabulary = FLYVO_DEFAULT_VOCAB;
  std::vector<Blackout> blackouts;
  long long max_frames = 0;
  bool verbose = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (arg == "--verbose") {
      verbose = true;
      continue;
    }
    if (i + 1 >= argc) return fail("option " + arg + " needs a value\n" + kUsage);
    const std::string value = argv[++i];
    if (arg == "--dataset") dataset_path = value;
    else if (arg == "--out") out_dir = value;
    else if (arg == "--groundtruth") groundtruth = value;
    else if (arg == "--config") config_path = value;
    else if (arg == "--depth-source") depth_source = value;
    else if (arg == "--vocabulary") vocabulary = value;
    else if (arg == "--blackout") {
      if (flyvo::Status s = parseBlackouts(value, &blackouts); !s) return fail("--blackout: " + s.message());
    }
    else if (arg == "--max-frames") {
      char* end = nullptr;
      max_frames = std::strtoll(value.c_str(), &end, 10);
      if (value.empty() || *end != '\0' || max_frames <= 0) {
        return fail("--max-frames '" + value + "': expected a positive integer");
      }
    } else {
      return fail("unknown option " + arg + "\n" + kUsage);
    }
  }
  if (dataset_path.empty()) return fail(std::string("--dataset is required\n") + kUsage);
  if (out_dir.empty()) return fail(std::string("--out is required\n") + kUsage);
  if (depth_source != "none" && depth_source != "groundtruth") {
    return fail("--depth-source '" + depth_source + "': expected 'none' or 'groundtruth'");
  }
  const bool gt_depth = depth_source == "groundtruth";

  flyvo::odometry::OdometryConfig oconfig;
  if (!config_path.empty()) {
    if (flyvo::Status s = parseConfigFile(config_path, &oconfig); !s) return fail(s.toString());
  }
  const flyvo::frontend::TrackerConfig& tconfig = oconfig.tracker;

  flyvo::hal::DatasetOptions dopt;
  dopt.groundtruth_path = groundtruth;
  auto dataset_r = flyvo::hal::openDataset(dataset_path, dopt);
  if (!dataset_r) return fail("dataset " + dataset_path + ": " + dataset_r.status().toString());
  flyvo::hal::Dataset dataset = std::move(*dataset_r);
  for (const std::string& w : dataset.warnings) std::fprintf(stderr, "flyvo-replay: warning: %s\n", w.c_str());
  const flyvo::CameraModel cam_in = dataset.camera;
  const std::string root = dataset.root;
  const flyvo::Trajectory gt = dataset.groundtruth;
  const std::string format_name = flyvo::hal::datasetFormatName(dataset.format);

  GroundTruthDepthSource depth;
  if (gt_depth) {
    if (flyvo::Status s = depth.open(root, cam_in); !s) return fail(s.toString());
  }

  // Monocular: the two-view initialiser bootstraps the map and the depth filter adds the
  // points of new keyframes. After a long loss the odometry re-initialises in a new world
  // frame at a new scale; only the first world's poses are evaluated (see metrics.json:
  // reinitialisations, poses_in_later_worlds).
  flyvo::odometry::Odometry odometry;
  if (flyvo::Status s = odometry.configure(oconfig, cam_in); !s) {
    return fail("odometry (camera from " + dataset.calibration_path + "): " + s.toString());
  }
  const flyvo::frontend::Tracker& tracker = odometry.tracker();
  const bool resampled = tconfig.resample_to_pinhole && cam_in.distortion != flyvo::DistortionModel::kNone;
  if (gt_depth) odometry.tracker().setDepthSource(&depth);
  std::unique_ptr<flyvo::reloc::MapRelocaliser> relocaliser;
  if (!gt_depth && vocabulary != "none" && tconfig.use_depth_filter) {
    auto r = flyvo::reloc::MapRelocaliser::create(flyvo::reloc::RelocaliserConfig{}, vocabulary, tracker.trackingCamera());
    if (!r) return fail(r.status().toString() + " (--vocabulary none runs without relocalisation)");
    relocaliser = std::move(*r);
    (void)odometry.setRelocaliser(relocaliser.get());
  }
  bool init_done = false;
  long init_attempts = 0;
  std::string init_last_reason;

  flyvo::hal::ReplayOptions ropt;
  ropt.max_frames = static_cast<std::size_t>(max_frames);
  flyvo::hal::ReplayCamera camera(std::move(dataset), ropt);
  flyvo::hal::StreamConfig sc;
  sc.width = cam_in.width;
  sc.height = cam_in.height;
  const flyvo::hal::ConfigResult cr = camera.configure(sc);
  if (cr.status == flyvo::hal::ConfigStatus::kInvalid) return fail("replay camera: " + cr.message);
  if (flyvo::Status s = camera.start(); !s) return fail("replay camera: " + s.toString());

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return fail(out_dir + ": cannot create output folder: " + ec.message());

  const std::size_t expected = camera.dataset().frames.size();
  flyvo::Trajectory estimate;
  estimate.reserve(expected + 1);
  std::vector<double> track_ms;
  track_ms.reserve(expected);
  double init_ms_total = 0.0;
  long frames = 0, tracked = 0, keyframes = 0, lost_events = 0, later_world_poses = 0, relocalisations = 0;
  std::int64_t t_first_ns = -1;
  flyvo::Image8 black;
  int last_blackout = -1;
  long frames_since_blackout = 0;  // frames of real images since the last blackout ended
  struct RelocEvent {
    std::int64_t t_ns;
    int blackout;
    long frames_after;
  };
  std::vector<RelocEvent> reloc_events;
  int reinits = 0;
  flyvo::frontend::TrackingState last_state = flyvo::frontend::TrackingState::kInitialising;
  const std::int64_t wall0 = nowNs();
  int exit_code = 0;
  for (;;) {
    flyvo::hal::FrameView fv;
    const flyvo::hal::DequeueResult dr = camera.dequeue(1'000'000'000, &fv);
    if (dr == flyvo::hal::DequeueResult::kEndOfStream) break;
    if (dr == flyvo::hal::DequeueResult::kTimeout) continue;
    if (dr != flyvo::hal::DequeueResult::kFrame) {
      std::fprintf(stderr, "flyvo-replay: replay camera: %s\n", camera.lastError().toString().c_str());
      exit_code = 1;
      break;
    }
    if (t_first_ns < 0) t_first_ns = fv.meta.t_ns;
    const double t_rel_s = 1e-9 * static_cast<double>(fv.meta.t_ns - t_first_ns);
    int in_blackout = -1;
    for (std::size_t b = 0; b < blackouts.size(); ++b) {
      if (t_rel_s >= blackouts[b].t0_s && t_rel_s < blackouts[b].t0_s + blackouts[b].duration_s) {
        in_blackout = static_cast<int>(b);
      }
    }
    if (in_blackout >= 0 && black.width() != fv.gray8.width) black = flyvo::Image8(fv.gray8.width, fv.gray8.height);
    const flyvo::ImageView8 img = in_blackout >= 0 ? std::as_const(black).view() : fv.gray8;
    if (in_blackout < 0 && last_blackout >= 0) ++frames_since_blackout;
    if (in_blackout >= 0) {
      last_blackout = in_blackout;
      frames_since_blackout = 0;
    }
    const std::int64_t t0 = nowNs();
    // Tracking time covers the tracker's frames only (not KLT/RANSAC initialisation).
    const bool ran_tracker = gt_depth || tracker.state() == flyvo::frontend::TrackingState::kTracking;
    const flyvo::odometry::OdometryResult o = odometry.processFrame(img, fv.meta.t_ns);
    const flyvo::frontend::FrameResult& r = o.frame;
    const bool first_world = o.reset_counter == 0;
    if (!gt_depth) init_last_reason = flyvo::initializer::initReasonName(odometry.lastInitReason());
    if (o.initialised_now) {
      ++init_attempts;
      init_done = true;
      // The reference frame's pose (the world origin) is known from now on: count it.
      if (first_world && o.init_reference) {
        estimate.push_back(*o.init_reference);
        ++tracked;
      }
      std::fprintf(stderr, "flyvo-replay: initialised at frame %ld (%s, %d points, reference t %lld ns, world %d)\n",
                   frames + 1, flyvo::initializer::twoViewModelName(o.init_model), o.init_points,
                   static_cast<long long>(o.init_reference ? o.init_reference->t_ns : 0), int{o.reset_counter});
    }
    reinits = o.reset_counter;
    if (o.relocalised_now) {
      ++relocalisations;
      reloc_events.push_back(RelocEvent{r.t_ns, last_blackout, frames_since_blackout});
    }
    const std::int64_t t1 = nowNs();
    const std::int64_t load_ns = gt_depth ? depth.takeLoadNs() : 0;
    camera.requeue(fv);
    // Tracking time covers the tracker's frames; the initialiser's (KLT and RANSAC, not the
    // steady state) are summed apart.
    if (ran_tracker) {
      track_ms.push_back(1e-6 * static_cast<double>(t1 - t0 - load_ns));
    } else {
      init_ms_total += 1e-6 * static_cast<double>(t1 - t0);
    }
    ++frames;
    if (r.pose_valid && first_world) {
      ++tracked;
      estimate.push_back(flyvo::StampedPose{r.t_ns, r.T_w_c});
    } else if (r.pose_valid) {
      ++later_world_poses;
    }
    if (r.is_keyframe) ++keyframes;
    if (verbose) {
      const Eigen::Vector3d p = r.T_w_c.translation();
      std::fprintf(stderr,
                   "frame %ld t %lld %s%s matches %d inliers %d align it %d rms %.2f patches %d | "
                   "reproj cand %d att %d fail warp/conv/photo %d/%d/%d | p %.4f %.4f %.4f\n",
                   frames, static_cast<long long>(r.t_ns), flyvo::frontend::trackingStateName(r.state),
                   r.is_keyframe ? " KF" : "", r.n_matches, r.n_inliers, r.align.iterations,
                   static_cast<double>(r.align.rms_residual), r.align.valid_patches, r.reproject.candidates,
                   r.reproject.attempts, r.reproject.fail_warp, r.reproject.fail_converge, r.reproject.fail_photo,
                   p.x(), p.y(), p.z());
    }
    if (verbose && relocaliser && r.state == flyvo::frontend::TrackingState::kLost) {
      const flyvo::reloc::RelocResult& rr = relocaliser->lastResult();
      std::fprintf(stderr, "  reloc: %s (keyframe %lld, %d matches, %d inliers, rms %.2f px, bow %.3f; %d keyframes indexed)\n",
                   rr.reason, static_cast<long long>(rr.keyframe_id), rr.matches, rr.inliers, rr.rms_px, rr.bow_score,
                   relocaliser->relocaliser().size());
    }
    if (r.state == flyvo::frontend::TrackingState::kLost && last_state != flyvo::frontend::TrackingState::kLost) {
      ++lost_events;
    }
    last_state = r.state;
  }
  camera.stop();
  const double wall_s = 1e-9 * static_cast<double>(nowNs() - wall0);
  if (gt_depth && !depth.lastError().empty()) {
    std::fprintf(stderr, "flyvo-replay: depth source: %s\n", depth.lastError().c_str());
  }
  for (const std::string& m : camera.skipMessages()) std::fprintf(stderr, "flyvo-replay: skipped: %s\n", m.c_str());

  const std::string traj_path = (fs::path(out_dir) / "trajectory.tum").string();
  if (flyvo::Status s = flyvo::io::writeTum(traj_path, estimate); !s) return fail(s.toString());

  const double p50 = percentile(track_ms, 0.5);
  const double p99 = percentile(track_ms, 0.99);
  const double fps = wall_s > 0.0 ? static_cast<double>(frames) / wall_s : 0.0;
  const double tracked_pct = frames > 0 ? 100.0 * static_cast<double>(tracked) / static_cast<double>(frames) : 0.0;

  std::string eval_note;
  bool have_eval = false;
  flyvo::eval::Metrics metrics;
  const std::string json_path = (fs::path(out_dir) / "metrics.json").string();
  if (gt.empty()) {
    eval_note = "no ground truth: evaluation skipped";
  } else if (estimate.size() < 10) {
    eval_note = "only " + std::to_string(estimate.size()) + " tracked poses: evaluation skipped";
  } else {
    flyvo::eval::EvalOptions eopt;
    eopt.alignment.mode = flyvo::eval::AlignMode::kSim3;
    auto m = flyvo::eval::evaluate(estimate, gt, eopt);
    if (!m) {
      eval_note = "evaluation failed: " + m.status().toString();
    } else {
      metrics = std::move(*m);
      have_eval = true;
      if (flyvo::Status s = flyvo::eval::writeMetricsJson(metrics, json_path); !s) return fail(s.toString());
      const std::string csv = (fs::path(out_dir) / "errors.csv").string();
      if (flyvo::Status s = flyvo::eval::writeErrorsCsv(metrics, csv); !s) return fail(s.toString());
      const std::string png = (fs::path(out_dir) / "trajectory.png").string();
      if (flyvo::Status s = flyvo::eval::writePlotPng(metrics, png); !s) return fail(s.toString());
    }
  }

  std::vector<std::pair<std::string, std::string>> keys = {
      {"dataset_format", jsonString(format_name)},
      {"frames", std::to_string(frames)},
      {"tracked_frames", std::to_string(tracked)},
      {"keyframes", std::to_string(keyframes)},
      {"lost_events", std::to_string(lost_events)},
      {"final_state", jsonString(flyvo::frontend::trackingStateName(last_state))},
      {"tracking_ms_p50", jsonNumber(p50)},
      {"tracking_ms_p99", jsonNumber(p99)},
      {"fps", jsonNumber(fps)},
      {"depth_source", jsonString(depth_source)},
      {"monocular", gt_depth ? "false" : "true"},
      {"camera_model", jsonString(flyvo::distortionModelName(cam_in.distortion))},
      {"images_undistorted", resampled ? "true" : "false"},
      {"evaluated", have_eval ? "true" : "false"},
  };
  if (!gt_depth) {
    keys.emplace_back("initialised", init_done ? "true" : "false");
    keys.emplace_back("init_last_reason", jsonString(init_last_reason));
    keys.emplace_back("depth_filter", tconfig.use_depth_filter ? "true" : "false");
    keys.emplace_back("depth_filter_points", std::to_string(tracker.convergedPoints()));
    keys.emplace_back("init_attempts", std::to_string(init_attempts));
    keys.emplace_back("reinitialisations", std::to_string(reinits));
    keys.emplace_back("poses_in_later_worlds", std::to_string(later_world_poses));
    keys.emplace_back("init_ms_total", jsonNumber(init_ms_total));
  }
  if (relocaliser) keys.emplace_back("relocalisations", std::to_string(relocalisations));
  std::string kidnap_line;
  if (!blackouts.empty()) {
    // One trial per blackout: the first relocalisation after it, how many real frames it took
    // and the position error there (Sim(3)-aligned, as the ATE).
    const std::string csv_path = (fs::path(out_dir) / "relocalisations.csv").string();
    std::ofstream csv(csv_path, std::ios::trunc);
    csv << "blackout,start_s,duration_s,recovered,frames_after_blackout,position_error_m\n";
    int recovered = 0, within5 = 0;
    double err_max = 0.0, err_sum = 0.0;
    int err_n = 0;
    for (std::size_t b = 0; b < blackouts.size(); ++b) {
      const RelocEvent* ev = nullptr;
      for (const RelocEvent& e : reloc_events) {
        if (e.blackout == static_cast<int>(b)) {
          ev = &e;
          break;
        }
      }
      double err = std::nan("");
      if (ev != nullptr && have_eval) {
        std::int64_t best_dt = INT64_MAX;
        for (const flyvo::eval::PoseError& pe : metrics.errors) {
          const std::int64_t dt = std::llabs(pe.t_ns - ev->t_ns);
          if (dt < best_dt) {
            best_dt = dt;
            err = pe.position_error_m;
          }
        }
      }
      if (ev != nullptr) {
        ++recovered;
        if (ev->frames_after <= 5) ++within5;
        if (std::isfinite(err)) {
          err_max = std::max(err_max, err);
          err_sum += err;
          ++err_n;
        }
      }
      csv << b << ',' << blackouts[b].t0_s << ',' << blackouts[b].duration_s << ',' << (ev ? 1 : 0) << ','
          << (ev ? ev->frames_after : -1) << ',' << jsonNumber(err) << '\n';
    }
    if (!csv) return fail(csv_path + ": write failed");
    keys.emplace_back("kidnaps", std::to_string(blackouts.size()));
    keys.emplace_back("kidnaps_recovered", std::to_string(recovered));
    keys.emplace_back("kidnaps_recovered_within_5_frames", std::to_string(within5));
    keys.emplace_back("reloc_position_error_max_m", jsonNumber(err_n > 0 ? err_max : std::nan("")));
    keys.emplace_back("reloc_position_error_mean_m", jsonNumber(err_n > 0 ? err_sum / err_n : std::nan("")));
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "flyvo-replay: kidnaps: %d of %zu recovered, %d within 5 frames; position error after "
                  "relocalisation mean %.4f m, max %.4f m\n",
                  recovered, blackouts.size(), within5, err_n > 0 ? err_sum / err_n : std::nan(""),
                  err_n > 0 ? err_max : std::nan(""));
    kidnap_line = buf;
  }
  if (!eval_note.empty()) keys.emplace_back("eval_note", jsonString(eval_note));
  if (flyvo::Status s = writeMergedJson(json_path, keys, have_eval); !s) return fail(s.toString());

  if (gt_depth) {
    std::printf("flyvo-replay: *** depth source = groundtruth: map points come from rendered depth maps; "
                "this is NOT monocular VO ***\n");
  } else if (!init_done) {
    std::printf("flyvo-replay: monocular: the two-view initialiser did not initialise (last reason: %s); "
                "no poses\n",
                init_last_reason.c_str());
  } else {
    std::printf("flyvo-replay: monocular (two-view initialiser + depth filter, %d filter points; arbitrary "
                "scale, Sim(3)-aligned)\n",
                tracker.convergedPoints());
  }
  std::string ate = "ATE n/a (" + eval_note + ")";
  if (have_eval) {
    char buf[160];
    std::snprintf(buf, sizeof(buf), "ATE RMSE %.4f m (%.2f %% of path), path %.2f m", metrics.ate_position_m.rmse,
                  metrics.ate_percent_of_path, metrics.path_length_m);
    ate = buf;
  }
  std::fputs(kidnap_line.c_str(), stdout);
  std::printf("flyvo-replay: %ld frames, %ld tracked (%.1f %%), %s, tracking %.2f ms p50 / %.2f ms p99, %.1f frames/s\n",
              frames, tracked, tracked_pct, ate.c_str(), p50, p99, fps);
  return exit_code;
}
