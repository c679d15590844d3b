#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>

#include <Eigen/Geometry>

#include "flyvo/eval/eval.h"

namespace flyvo::eval {
namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

Result<File> openForWrite(const std::string& path) {
  File f(std::fopen(path.c_str(), "w"));
  if (!f) return Status(Errc::kIo, path + ": cannot open for writing: " + std::strerror(errno));
  return f;
}

Status finish(File f, const std::string& path) {
  const bool write_failed = std::ferror(f.get()) != 0;
  const bool close_failed = std::fclose(f.release()) != 0;
  if (write_failed || close_failed) {
    return {Errc::kIo, path + ": write failed: " + std::strerror(errno)};
  }
  return Status::ok();
}

// JSON has no NaN or infinity; "null" says "not computed".
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string fmt(const char* format, double v) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

double rotationAngleDeg(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(Eigen::Quaterniond(R).normalized()).angle() * 180.0 / 3.14159265358979323846;
}

// Writes `"<prefix>_<stat><suffix>": value,` for the usual statistics.
void writeStats(std::FILE* f, const char* prefix, const char* suffix, const ErrorStats& s) {
  std::fprintf(f, "  \"%s_rmse%s\": %s,\n", prefix, suffix, num(s.rmse).c_str());
  std::fprintf(f, "  \"%s_mean%s\": %s,\n", prefix, suffix, num(s.mean).c_str());
  std::fprintf(f, "  \"%s_median%s\": %s,\n", prefix, suffix, num(s.median).c_str());
  std::fprintf(f, "  \"%s_std%s\": %s,\n", prefix, suffix, num(s.std).c_str());
  std::fprintf(f, "  \"%s_min%s\": %s,\n", prefix, suffix, num(s.min).c_str());
  std::fprintf(f, "  \"%s_max%s\": %s,\n", prefix, suffix, num(s.max).c_str());
}

}  // namespace

std::string summary(const Metrics& m) {
  const Alignment& a = m.alignment;
  std::string s = "Matched " + std::to_string(m.matched) + " of " + std::to_string(m.estimate_frames) +
                  " estimate poses to " + std::to_string(m.groundtruth_frames) + " ground-truth poses (worst |dt| " +
                  std::to_string(m.max_abs_dt_ns) + " ns). ";
  if (a.mode == AlignMode::kNone) {
    s += "No alignment. ";
  } else {
    s += std::string(alignModeName(a.mode)) + " alignment on " +
         (a.poses_used == m.matched ? "all " + std::to_string(a.poses_used)
                                    : "the first " + std::to_string(a.poses_used)) +
         " poses: rotation " + fmt("%.3f", rotationAngleDeg(a.T_gt_est.R_gt_est)) + " deg, translation " +
         fmt("%.3f", a.T_gt_est.t_gt_est.norm()) + " m, scale " + fmt("%.5f", a.T_gt_est.scale) + ". ";
  }
  s += "ATE RMSE " + fmt("%.4f", m.ate_position_m.rmse) + " m (mean " + fmt("%.4f", m.ate_position_m.mean) +
       ", median " + fmt("%.4f", m.ate_position_m.median) + ", max " + fmt("%.4f", m.ate_position_m.max) + "), " +
       fmt("%.3f", m.ate_percent_of_path) + " % of the " + fmt("%.2f", m.path_length_m) + " m path; rotation RMSE " +
       fmt("%.3f", m.ate_rotation_deg.rmse) + " deg. ";
  if (m.rpe.empty()) {
    s += "RPE: the path is too short for any segment. ";
  } else {
    s += "RPE over " + std::to_string(m.rpe.size()) + " lengths (" + fmt("%.3g", m.rpe.front().length_m) + " to " +
         fmt("%.3g", m.rpe.back().length_m) + " m, " + std::to_string(m.rpe_trans_percent.count) +
         " segments): translation " + fmt("%.3f", m.rpe_trans_percent.mean) + " % and rotation " +
         fmt("%.4f", m.rpe_rot_deg_per_m.mean) + " deg/m (means). ";
  }
  s += "Per frame: " + fmt("%.4f", m.rpe_frame_trans_m.rmse) + " m and " + fmt("%.4f", m.rpe_frame_rot_deg.rmse) +
       " deg RMSE. ";
  s += "Sim(3) scale " + fmt("%.5f", m.sim3_scale) + " (estimate " + fmt("%+.2f", m.scale_error_percent) +
       " % vs truth); scale drift " + fmt("%+.2f", m.scale_drift_percent) + " % across " +
       std::to_string(m.scale_segments.size()) + " stretches.";
  return s;
}

Status writeMetricsJson(const Metrics& m, const std::string& path) {
  Result<File> file = openForWrite(path);
  if (!file) return file.status();
  std::FILE* f = file->get();
  const Sim3Transform& T = m.alignment.T_gt_est;
  std::fprintf(f, "{\n");
  std::fprintf(f, "  \"frames\": %d,\n", m.estimate_frames);
  std::fprintf(f, "  \"groundtruth_frames\": %d,\n", m.groundtruth_frames);
  std::fprintf(f, "  \"matched\": %d,\n", m.matched);
  std::fprintf(f, "  \"max_abs_dt_ns\": %lld,\n", static_cast<long long>(m.max_abs_dt_ns));
  std::fprintf(f, "  \"alignment\": {\n");
  std::fprintf(f, "    \"mode\": \"%s\",\n", alignModeName(m.alignment.mode));
  std::fprintf(f, "    \"poses_used\": %d,\n", m.alignment.poses_used);
  std::fprintf(f, "    \"rotation_gt_est\": [");
  for (int r = 0; r < 3; ++r) {
    std::fprintf(f, "%s[%s, %s, %s]", r ? ", " : "", num(T.R_gt_est(r, 0)).c_str(), num(T.R_gt_est(r, 1)).c_str(),
                 num(T.R_gt_est(r, 2)).c_str());
  }
  std::fprintf(f, "],\n");
  std::fprintf(f, "    \"rotation_deg\": %s,\n", num(rotationAngleDeg(T.R_gt_est)).c_str());
  std::fprintf(f, "    \"translation_gt_est_m\": [%s, %s, %s],\n", num(T.t_gt_est.x()).c_str(),
               num(T.t_gt_est.y()).c_str(), num(T.t_gt_est.z()).c_str());
  std::fprintf(f, "    \"scale\": %s\n", num(T.scale).c_str());
  std::fprintf(f, "  },\n");
  std::fprintf(f, "  \"scale\": %s,\n", num(m.sim3_scale).c_str());
  std::fprintf(f, "  \"scale_error_percent\": %s,\n", num(m.scale_error_percent).c_str());
  std::fprintf(f, "  \"scale_drift_percent\": %s,\n", num(m.scale_drift_percent).c_str());
  std::fprintf(f, "  \"scale_segment_std_percent\": %s,\n", num(m.scale_segment_std_percent).c_str());
  std::fprintf(f, "  \"scale_segments\": [");
  for (std::size_t i = 0; i < m.scale_segments.size(); ++i) {
    const ScaleSegment& s = m.scale_segments[i];
    std::fprintf(f, "%s\n    {\"start_m\": %s, \"end_m\": %s, \"poses\": %d, \"scale\": %s}", i ? "," : "",
                 num(s.start_m).c_str(), num(s.end_m).c_str(), s.poses, num(s.scale).c_str());
  }
  std::fprintf(f, "%s],\n", m.scale_segments.empty() ? "" : "\n  ");
  writeStats(f, "ate", "_m", m.ate_position_m);
  writeStats(f, "ate_rot", "_deg", m.ate_rotation_deg);
  std::fprintf(f, "  \"path_length_m\": %s,\n", num(m.path_length_m).c_str());
  std::fprintf(f, "  \"ate_percent_of_path\": %s,\n", num(m.ate_percent_of_path).c_str());
  std::fprintf(f, "  \"rpe_segments\": %d,\n", m.rpe_trans_percent.count);
  writeStats(f, "rpe_trans", "_percent", m.rpe_trans_percent);
  writeStats(f, "rpe_rot", "_deg_per_m", m.rpe_rot_deg_per_m);
  writeStats(f, "rpe_frame_trans", "_m", m.rpe_frame_trans_m);
  writeStats(f, "rpe_frame_rot", "_deg", m.rpe_frame_rot_deg);
  std::fprintf(f, "  \"rpe_lengths\": [");
  for (std::size_t i = 0; i < m.rpe.size(); ++i) {
    const RpeLength& r = m.rpe[i];
    std::fprintf(f,
                 "%s\n    {\"length_m\": %s, \"segments\": %d, \"trans_mean_percent\": %s, "
                 "\"trans_rmse_percent\": %s, \"trans_max_percent\": %s, "
                 "\"rot_mean_deg_per_m\": %s, \"rot_rmse_deg_per_m\": %s, "
                 "\"rot_max_deg_per_m\": %s}",
                 i ? "," : "", num(r.length_m).c_str(), r.trans_percent.count, num(r.trans_percent.mean).c_str(),
                 num(r.trans_percent.rmse).c_str(), num(r.trans_percent.max).c_str(), num(r.rot_deg_per_m.mean).c_str(),
                 num(r.rot_deg_per_m.rmse).c_str(), num(r.rot_deg_per_m.max).c_str());
  }
  std::fprintf(f, "%s]\n", m.rpe.empty() ? "" : "\n  ");
  std::fprintf(f, "}\n");
  return finish(std::move(file).value(), path);
}

Status writeErrorsCsv(const Metrics& m, const std::string& path) {
  Result<File> file = openForWrite(path);
  if (!file) return file.status();
  std::FILE* f = file->get();
  std::fprintf(f,
               "t_ns,t_s,position_error_m,rotation_error_deg,est_x_m,est_y_m,est_z_m,gt_x_m,"
               "gt_y_m,gt_z_m\n");
  for (const PoseError& e : m.errors) {
    std::fprintf(f, "%lld,%.9f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", static_cast<long long>(e.t_ns),
                 static_cast<double>(e.t_ns) * 1e-9, e.position_error_m, e.rotation_error_deg, e.p_est_aligned.x(),
                 e.p_est_aligned.y(), e.p_est_aligned.z(), e.p_gt.x(), e.p_gt.y(), e.p_gt.z());
  }
  return finish(std::move(file).value(), path);
}

Status writeReports(const Metrics& metrics, const std::string& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return {Errc::kIo, out_dir + ": cannot create the output folder: " + ec.message()};
  if (Status s = writeMetricsJson(metrics, out_dir + "/metrics.json"); !s) return s;
  if (Status s = writeErrorsCsv(metrics, out_dir + "/errors.csv"); !s) return s;
  return writePlotPng(metrics, out_dir + "/plot.png");
}

}  // namespace flyvo::eval
