// The replay's report: trajectory.tum, eval's metrics.json (merged with the replay's keys),
// errors.csv, trajectory.png, relocalisations.csv for kidnap trials, and the summary lines.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "flyvo/eval/eval.h"
#include "flyvo/io/trajectory_io.h"
#include "session.h"

namespace flyvo::app {

namespace {

namespace fs = std::filesystem;

using Keys = std::vector<std::pair<std::string, std::string>>;

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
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
Status writeMergedJson(const std::string& path, const Keys& keys, bool have_eval) {
  std::string body;
  if (have_eval) {
    std::ifstream in(path);
    if (!in) return {Errc::kIo, path + ": cannot read back eval's metrics"};
    std::stringstream ss;
    ss << in.rdbuf();
    body = ss.str();
    const auto close = body.rfind('}');
    if (close == std::string::npos) return {Errc::kCorrupt, path + ": eval's metrics are not a JSON object"};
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
  if (!out) return {Errc::kIo, path + ": cannot open for writing"};
  out << body;
  if (!out) return {Errc::kIo, path + ": write failed"};
  return Status::ok();
}

struct Evaluation {
  bool have_eval = false;
  std::string note;  // why there is none
  eval::Metrics metrics;
  // A metric run (the planar model, a depth source): the ATE without a scale, after an SE(3)
  // and an SE(2) (position and yaw) alignment.
  bool metric = false;
  eval::Metrics se3, se2;
};

bool isMetric(const ReplaySession& s) {
  return s.gt_depth || s.settings.odometry.tracker.motion_model == frontend::MotionModel::kPlanar;
}

// The metric alignments of a run whose Sim(3) evaluation succeeded.
void evaluateMetric(const ReplaySession& s, const ReplayStats& st, Evaluation* e) {
  eval::EvalOptions eopt;
  eopt.alignment.mode = eval::AlignMode::kSE3;
  auto se3 = eval::evaluate(st.estimate, s.groundtruth, eopt);
  eopt.alignment.mode = eval::AlignMode::kPosYaw;
  auto se2 = eval::evaluate(st.estimate, s.groundtruth, eopt);
  if (!se3 || !se2) return;
  e->se3 = std::move(*se3);
  e->se2 = std::move(*se2);
  e->metric = true;
}

void metricKeys(const Evaluation& e, Keys* keys) {
  if (!e.metric) return;
  keys->emplace_back("ate_se3_rmse_m", jsonNumber(e.se3.ate_position_m.rmse));
  keys->emplace_back("ate_se3_percent_of_path", jsonNumber(e.se3.ate_percent_of_path));
  keys->emplace_back("ate_se3_rot_rmse_deg", jsonNumber(e.se3.ate_rotation_deg.rmse));
  keys->emplace_back("ate_se2_rmse_m", jsonNumber(e.se2.ate_position_m.rmse));
  keys->emplace_back("ate_se2_percent_of_path", jsonNumber(e.se2.ate_percent_of_path));
}

// Sim(3)-aligned against the ground truth, with eval's files written.
Status evaluate(const ReplaySession& s, const ReplayStats& st, const fs::path& out, Evaluation* e) {
  if (s.groundtruth.empty()) {
    e->note = "no ground truth: evaluation skipped";
    return Status::ok();
  }
  if (st.estimate.size() < 10) {
    e->note = "only " + std::to_string(st.estimate.size()) + " tracked poses: evaluation skipped";
    return Status::ok();
  }
  eval::EvalOptions eopt;
  eopt.alignment.mode = eval::AlignMode::kSim3;
  auto m = eval::evaluate(st.estimate, s.groundtruth, eopt);
  if (!m) {
    e->note = "evaluation failed: " + m.status().toString();
    return Status::ok();
  }
  e->metrics = std::move(*m);
  e->have_eval = true;
  if (isMetric(s)) evaluateMetric(s, st, e);
  if (Status r = eval::writeMetricsJson(e->metrics, (out / "metrics.json").string()); !r) return r;
  if (Status r = eval::writeErrorsCsv(e->metrics, (out / "errors.csv").string()); !r) return r;
  return eval::writePlotPng(e->metrics, (out / "trajectory.png").string());
}

// One trial per blackout: the first relocalisation after it, how many real frames it took and
// the position error there (Sim(3)-aligned, as the ATE). Returns the summary line.
Status kidnapReport(const ReplayArgs& args, const ReplayStats& st, const Evaluation& e, Keys* keys, std::string* line) {
  const std::string csv_path = (fs::path(args.out_dir) / "relocalisations.csv").string();
  std::ofstream csv(csv_path, std::ios::trunc);
  csv << "blackout,start_s,duration_s,recovered,frames_after_blackout,position_error_m\n";
  int recovered = 0, within5 = 0;
  double err_max = 0.0, err_sum = 0.0;
  int err_n = 0;
  for (std::size_t b = 0; b < args.blackouts.size(); ++b) {
    const auto it = std::find_if(st.reloc_events.begin(), st.reloc_events.end(),
                                 [&](const RelocEvent& ev) { return ev.blackout == static_cast<int>(b); });
    const RelocEvent* ev = it == st.reloc_events.end() ? nullptr : &*it;
    double err = std::nan("");
    if (ev != nullptr && e.have_eval) {
      std::int64_t best_dt = INT64_MAX;
      for (const eval::PoseError& pe : e.metrics.errors) {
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
    csv << b << ',' << args.blackouts[b].t0_s << ',' << args.blackouts[b].duration_s << ',' << (ev ? 1 : 0) << ','
        << (ev ? ev->frames_after : -1) << ',' << jsonNumber(err) << '\n';
  }
  if (!csv) return {Errc::kIo, csv_path + ": write failed"};
  const double err_mean = err_n > 0 ? err_sum / err_n : std::nan("");
  err_max = err_n > 0 ? err_max : std::nan("");
  keys->emplace_back("kidnaps", std::to_string(args.blackouts.size()));
  keys->emplace_back("kidnaps_recovered", std::to_string(recovered));
  keys->emplace_back("kidnaps_recovered_within_5_frames", std::to_string(within5));
  keys->emplace_back("reloc_position_error_max_m", jsonNumber(err_max));
  keys->emplace_back("reloc_position_error_mean_m", jsonNumber(err_mean));
  char buf[200];
  std::snprintf(buf, sizeof(buf),
                "flyvo-replay: kidnaps: %d of %zu recovered, %d within 5 frames; position error after "
                "relocalisation mean %.4f m, max %.4f m\n",
                recovered, args.blackouts.size(), within5, err_mean, err_max);
  *line = buf;
  return Status::ok();
}

Keys replayKeys(const ReplaySession& s, const ReplayArgs& args, const ReplayStats& st, const Evaluation& e, double p50,
                double p99, double fps) {
  const frontend::TrackerConfig& tc = s.settings.odometry.tracker;
  const bool resampled = tc.resample_to_pinhole && s.cam_in.distortion != DistortionModel::kNone;
  Keys keys = {
      {"dataset_format", jsonString(s.format_name)},
      {"frames", std::to_string(st.frames)},
      {"tracked_frames", std::to_string(st.tracked)},
      {"skipped_frames", std::to_string(st.skipped)},
      {"dropped_frames", "0"},
      {"keyframes", std::to_string(st.keyframes)},
      {"lost_events", std::to_string(st.lost_events)},
      {"final_state", jsonString(frontend::trackingStateName(st.last_state))},
      {"tracking_ms_p50", jsonNumber(p50)},
      {"tracking_ms_p99", jsonNumber(p99)},
      {"fps", jsonNumber(fps)},
      {"depth_source", jsonString(args.depth_source)},
      {"monocular", s.gt_depth ? "false" : "true"},
      {"camera_model", jsonString(distortionModelName(s.cam_in.distortion))},
      {"images_undistorted", resampled ? "true" : "false"},
      {"evaluated", e.have_eval ? "true" : "false"},
  };
  if (!s.gt_depth) {
    keys.emplace_back("initialised", st.init_done ? "true" : "false");
    keys.emplace_back("init_last_reason", jsonString(st.init_last_reason));
    keys.emplace_back("depth_filter", tc.use_depth_filter ? "true" : "false");
    keys.emplace_back("depth_filter_points", std::to_string(s.odometry.tracker().convergedPoints()));
    keys.emplace_back("init_attempts", std::to_string(st.init_attempts));
    keys.emplace_back("reinitialisations", std::to_string(st.reinits));
    keys.emplace_back("poses_in_later_worlds", std::to_string(st.later_world_poses));
    keys.emplace_back("init_ms_total", jsonNumber(st.init_ms_total));
  }
  if (s.relocaliser) keys.emplace_back("relocalisations", std::to_string(st.relocalisations));
  if (tc.motion_model == frontend::MotionModel::kPlanar) keys.emplace_back("motion_model", jsonString("planar"));
  metricKeys(e, &keys);
  return keys;
}

void printSummary(const ReplaySession& s, const ReplayStats& st, const Evaluation& e, const std::string& kidnap_line,
                  double p50, double p99, double fps) {
  if (s.gt_depth) {
    std::printf(
        "flyvo-replay: *** depth source = groundtruth: map points come from rendered depth maps; "
        "this is NOT monocular VO ***\n");
  } else if (!st.init_done && s.settings.odometry.tracker.motion_model == frontend::MotionModel::kPlanar) {
    std::printf(
        "flyvo-replay: monocular, planar: no frame gave tracker.min_init_points corners on the ground; no "
        "poses\n");
  } else if (!st.init_done) {
    std::printf(
        "flyvo-replay: monocular: the two-view initialiser did not initialise (last reason: %s); "
        "no poses\n",
        st.init_last_reason.c_str());
  } else if (s.settings.odometry.tracker.motion_model == frontend::MotionModel::kPlanar) {
    std::printf(
        "flyvo-replay: monocular, planar (map from the ground plane at the camera's height; metric "
        "scale)\n");
  } else {
    std::printf(
        "flyvo-replay: monocular (two-view initialiser + depth filter, %d filter points; arbitrary "
        "scale, Sim(3)-aligned)\n",
        s.odometry.tracker().convergedPoints());
  }
  if (e.metric) {
    std::printf(
        "flyvo-replay: metric ATE RMSE %.4f m (%.2f %% of path) SE(3)-aligned, %.4f m (%.2f %%) SE(2)-aligned; "
        "scale error %+.2f %%\n",
        e.se3.ate_position_m.rmse, e.se3.ate_percent_of_path, e.se2.ate_position_m.rmse, e.se2.ate_percent_of_path,
        e.metrics.scale_error_percent);
  }
  std::string ate = "ATE n/a (" + e.note + ")";
  if (e.have_eval) {
    char buf[160];
    std::snprintf(buf, sizeof(buf), "ATE RMSE %.4f m (%.2f %% of path), path %.2f m", e.metrics.ate_position_m.rmse,
                  e.metrics.ate_percent_of_path, e.metrics.path_length_m);
    ate = buf;
  }
  std::fputs(kidnap_line.c_str(), stdout);
  const double tracked_pct =
      st.frames > 0 ? 100.0 * static_cast<double>(st.tracked) / static_cast<double>(st.frames) : 0.0;
  std::printf(
      "flyvo-replay: %ld frames, %ld tracked (%.1f %%), %ld skipped, %s, tracking %.2f ms p50 / %.2f ms p99, "
      "%.1f frames/s\n",
      st.frames, st.tracked, tracked_pct, st.skipped, ate.c_str(), p50, p99, fps);
}

}  // namespace

const char* const kReplayOutputs[7] = {"trajectory.tum",         "metrics.json",        "errors.csv",
                                       "trajectory.png",         "relocalisations.csv", "loops.csv",
                                       "keyframes_optimised.tum"};

Status clearReplayOutputs(const std::string& out_dir, std::string* removed) {
  for (const char* name : kReplayOutputs) {
    const fs::path p = fs::path(out_dir) / name;
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(p, ec);
    if (st.type() == fs::file_type::not_found) continue;
    if (st.type() != fs::file_type::regular && st.type() != fs::file_type::symlink) {
      return {Errc::kInvalid, p.string() + ": is not a file; flyvo-replay writes a file of this name"};
    }
    if (!fs::remove(p, ec) || ec) return {Errc::kIo, p.string() + ": cannot remove the earlier run's file"};
    *removed += (removed->empty() ? "" : ", ") + std::string(name);
  }
  return Status::ok();
}

Status writeReplayReport(const ReplaySession& s, const ReplayArgs& args, const ReplayStats& st) {
  const fs::path out(args.out_dir);
  if (Status r = io::writeTum((out / "trajectory.tum").string(), st.estimate); !r) return {r.code(), r.toString()};
  const double p50 = percentile(st.track_ms, 0.5);
  const double p99 = percentile(st.track_ms, 0.99);
  const double fps = st.wall_s > 0.0 ? static_cast<double>(st.frames) / st.wall_s : 0.0;
  Evaluation e;
  if (Status r = evaluate(s, st, out, &e); !r) return {r.code(), r.toString()};
  Keys keys = replayKeys(s, args, st, e, p50, p99, fps);
  std::string kidnap_line;
  if (!args.blackouts.empty()) {
    if (Status r = kidnapReport(args, st, e, &keys, &kidnap_line); !r) return r;
  }
  if (Status r = writeLoopReport(s, args, st, &keys); !r) return r;
  if (!e.note.empty()) keys.emplace_back("eval_note", jsonString(e.note));
  if (Status r = writeMergedJson((out / "metrics.json").string(), keys, e.have_eval); !r)
    return {r.code(), r.toString()};
  printSummary(s, st, e, kidnap_line, p50, p99, fps);
  return Status::ok();
}

}  // namespace flyvo::app
