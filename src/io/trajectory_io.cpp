#include "flyvo/io/trajectory_io.h"

#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string_view>
#include <vector>

#include "flyvo/core/file.h"
#include "flyvo/io/text_parse.h"

namespace flyvo::io {

namespace fs = std::filesystem;

const char* trajectoryFormatName(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::kAuto: return "auto";
    case TrajectoryFormat::kTum: return "TUM";
    case TrajectoryFormat::kEuroc: return "EuRoC csv";
    case TrajectoryFormat::kKitti: return "KITTI poses";
    case TrajectoryFormat::kUzhVamr: return "UZH VAMR poses";
  }
  return "unknown";
}

namespace {

// Builds the trajectory pose by pose, enforcing strictly increasing time with a message that
// names both offending lines.
class TrajectoryBuilder {
 public:
  TrajectoryBuilder(const std::string& path, const TrajectoryReadOptions& options) : path_(path), options_(options) {}

  Status add(int line, std::int64_t t_ns, const SE3& T_w_x) {
    if (!trajectory_.empty() && t_ns <= trajectory_.back().t_ns) {
      return Status(Errc::kInvalid, where(path_, line) + ": timestamp " + formatNsAsSeconds(t_ns) +
                                        " s is not after the previous one (" +
                                        formatNsAsSeconds(trajectory_.back().t_ns) + " s at line " +
                                        std::to_string(previous_line_) + "): timestamps must increase");
    }
    previous_line_ = line;
    trajectory_.push_back({t_ns, options_.T_imu_cam ? T_w_x * *options_.T_imu_cam : T_w_x});
    return Status::ok();
  }

  Result<Trajectory> finish(const char* format) {
    if (trajectory_.empty()) {
      return Status(Errc::kInvalid, path_ + ": empty " + std::string(format) + " trajectory file (no poses)");
    }
    return std::move(trajectory_);
  }

 private:
  const std::string& path_;
  const TrajectoryReadOptions& options_;
  Trajectory trajectory_;
  int previous_line_ = 0;
};

// Parses fields[first .. first+count) as doubles into out; the message names the field.
Status parseNumbers(const std::vector<std::string_view>& fields, std::size_t first, std::size_t count,
                    const std::string& path, int line, double* out) {
  for (std::size_t k = 0; k < count; ++k) {
    const std::string_view token = fields[first + k];
    if (!parseDouble(token, &out[k]) || !std::isfinite(out[k])) {
      return Status(Errc::kCorrupt, where(path, line) + ": field " + std::to_string(first + k + 1) + " ('" +
                                        std::string(token) + "') is not a finite number");
    }
  }
  return Status::ok();
}

Status checkFieldCount(const std::vector<std::string_view>& fields, std::size_t min_count, bool exact,
                       const std::string& path, int line, const char* layout) {
  if (fields.size() < min_count || (exact && fields.size() != min_count)) {
    return Status(Errc::kCorrupt, where(path, line) + ": expected " + std::to_string(min_count) +
                                      (exact ? "" : " or more") + " fields (" + layout + "), found " +
                                      std::to_string(fields.size()));
  }
  return Status::ok();
}

// A quaternion far from unit norm means a wrong column order or a corrupt line, not rounding.
Status makeQuaternion(double w, double x, double y, double z, const std::string& path, int line,
                      Eigen::Quaterniond* q) {
  const double norm = std::sqrt(w * w + x * x + y * y + z * z);
  if (std::fabs(norm - 1.0) > 0.05) {
    return Status(Errc::kInvalid, where(path, line) + ": quaternion norm is " + std::to_string(norm) +
                                      ", expected 1 (wrong column order?)");
  }
  *q = Eigen::Quaterniond(w / norm, x / norm, y / norm, z / norm);
  return Status::ok();
}

Status makeRotationMatrix(const double* r, const std::string& path, int line, Eigen::Matrix3d* R) {
  *R << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  const double orthogonality = (R->transpose() * *R - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-3 || R->determinant() < 0.0) {
    return Status(Errc::kInvalid, where(path, line) + ": the 3x3 block is not a rotation (|R^T R - I| = " +
                                      std::to_string(orthogonality) + ")");
  }
  return Status::ok();
}

std::string findKittiTimes(const std::string& poses_path) {
  const fs::path poses(poses_path);
  const fs::path dir = poses.parent_path();
  const std::array<fs::path, 3> candidates = {dir / "times.txt", dir.parent_path() / "times.txt",
                                              dir.parent_path() / "sequences" / poses.stem() / "times.txt"};
  for (const fs::path& candidate : candidates) {
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return candidate.string();
  }
  return {};
}

}  // namespace

namespace {

// TUM and EuRoC csv share one line layout, a timestamp then position then quaternion; they differ
// in separator strictness, timestamp unit and quaternion order.
struct StampedPoseLayout {
  const char* name;
  const char* fields;
  bool exact_field_count;
  bool t_in_seconds;
  bool w_first;
};

Result<Trajectory> readStampedPoses(const std::string& path, const TrajectoryReadOptions& options,
                                    const StampedPoseLayout& layout) {
  Result<TextFile> file = readTextFile(path);
  if (!file) return file.status();
  TrajectoryBuilder builder(path, options);
  std::vector<std::string_view> fields;
  for (const TextLine& line : file->data) {
    splitFields(line.text, &fields);
    if (Status s = checkFieldCount(fields, 8, layout.exact_field_count, path, line.number, layout.fields); !s) {
      return s;
    }
    std::int64_t t_ns = 0;
    const bool t_ok = layout.t_in_seconds ? parseSecondsToNs(fields[0], &t_ns) : parseInt64(fields[0], &t_ns);
    if (!t_ok) {
      return Status(Errc::kCorrupt, where(path, line.number) + ": timestamp '" + std::string(fields[0]) +
                                        (layout.t_in_seconds ? "' is not a number of seconds"
                                                             : "' is not an integer number of nanoseconds"));
    }
    double v[7];
    if (Status s = parseNumbers(fields, 1, 7, path, line.number, v); !s) return s;
    Eigen::Quaterniond q;
    const Status qs = layout.w_first ? makeQuaternion(v[3], v[4], v[5], v[6], path, line.number, &q)
                                     : makeQuaternion(v[6], v[3], v[4], v[5], path, line.number, &q);
    if (!qs) return qs;
    if (Status s = builder.add(line.number, t_ns, SE3(q, Eigen::Vector3d(v[0], v[1], v[2]))); !s) return s;
  }
  return builder.finish(layout.name);
}

}  // namespace

Result<Trajectory> readTum(const std::string& path, const TrajectoryReadOptions& options) {
  return readStampedPoses(path, options, {"TUM", "t tx ty tz qx qy qz qw", true, true, false});
}

Result<Trajectory> readEurocCsv(const std::string& path, const TrajectoryReadOptions& options) {
  return readStampedPoses(path, options, {"EuRoC csv", "t_ns,px,py,pz,qw,qx,qy,qz", false, false, true});
}

Result<Trajectory> readKittiPoses(const std::string& path, const TrajectoryReadOptions& options) {
  Result<TextFile> file = readTextFile(path);
  if (!file) return file.status();
  const std::string times_path = options.kitti_times_path.empty() ? findKittiTimes(path) : options.kitti_times_path;
  if (times_path.empty()) {
    return Status(Errc::kNotFound, path +
                                       ": KITTI poses need times.txt; none beside the file, in its parent, "
                                       "or in sequences/<stem>/ (set kitti_times_path)");
  }
  Result<TextFile> times = readTextFile(times_path);
  if (!times) return times.status();
  if (!file->data.empty() && times->data.size() < file->data.size()) {
    return Status(Errc::kInvalid, times_path + ": has " + std::to_string(times->data.size()) + " timestamps but " +
                                      path + " has " + std::to_string(file->data.size()) + " poses");
  }
  TrajectoryBuilder builder(path, options);
  std::vector<std::string_view> fields;
  for (std::size_t i = 0; i < file->data.size(); ++i) {
    const TextLine& line = file->data[i];
    const TextLine& time_line = times->data[i];
    std::int64_t t_ns = 0;
    if (!parseSecondsToNs(time_line.text, &t_ns)) {
      return Status(Errc::kCorrupt,
                    where(times_path, time_line.number) + ": '" + time_line.text + "' is not a number of seconds");
    }
    splitFields(line.text, &fields);
    if (Status s = checkFieldCount(fields, 12, true, path, line.number, "row-major 3x4 [R|t]"); !s) return s;
    double v[12];
    if (Status s = parseNumbers(fields, 0, 12, path, line.number, v); !s) return s;
    const double r[9] = {v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]};
    Eigen::Matrix3d R;
    if (Status s = makeRotationMatrix(r, path, line.number, &R); !s) return s;
    if (Status s = builder.add(line.number, t_ns, SE3(R, Eigen::Vector3d(v[3], v[7], v[11]))); !s) {
      return Status(s.code(), s.message() + " (timestamps from " + times_path + ")");
    }
  }
  return builder.finish("KITTI poses");
}

Result<Trajectory> readUzhVamrPoses(const std::string& path, const TrajectoryReadOptions& options) {
  if (!(options.vamr_rate_hz > 0.0) || !std::isfinite(options.vamr_rate_hz)) {
    return Status(Errc::kInvalid, path + ": vamr_rate_hz must be > 0, got " + std::to_string(options.vamr_rate_hz));
  }
  Result<TextFile> file = readTextFile(path);
  if (!file) return file.status();
  TrajectoryBuilder builder(path, options);
  std::vector<std::string_view> fields;
  const double period_ns = 1e9 / options.vamr_rate_hz;
  for (const TextLine& line : file->data) {
    splitFields(line.text, &fields);
    if (Status s = checkFieldCount(fields, 6, true, path, line.number, "wx wy wz tx ty tz"); !s) return s;
    double v[6];
    if (Status s = parseNumbers(fields, 0, 6, path, line.number, v); !s) return s;
    // The file gives cam_T_w (P_C = R(w) P_W + t); flyvo keeps T_w_c.
    const SE3 T_c_w(expSO3(Eigen::Vector3d(v[0], v[1], v[2])), Eigen::Vector3d(v[3], v[4], v[5]));
    const std::int64_t t_ns = options.vamr_t0_ns + std::llround(static_cast<double>(line.number - 1) * period_ns);
    if (Status s = builder.add(line.number, t_ns, T_c_w.inverse()); !s) return s;
  }
  return builder.finish("UZH VAMR poses");
}

Result<TrajectoryFormat> detectTrajectoryFormat(const std::string& path) {
  if (Status s = checkInputFile(path, "trajectory file", kMaxTextFileBytes); !s) return s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(Errc::kIo, path + ": cannot open file");
  std::string text;
  int number = 0;
  std::vector<std::string_view> fields;
  while (std::getline(in, text)) {
    ++number;
    const std::size_t first = text.find_first_not_of(" \t\r");
    if (first == std::string::npos || text[first] == '#') continue;
    if (text.find(',') != std::string::npos) return TrajectoryFormat::kEuroc;
    splitFields(text, &fields);
    switch (fields.size()) {
      case 8: return TrajectoryFormat::kTum;
      case 12: return TrajectoryFormat::kKitti;
      case 6: return TrajectoryFormat::kUzhVamr;
      default:
        return Status(Errc::kUnsupported, where(path, number) + ": cannot tell the trajectory format from " +
                                              std::to_string(fields.size()) +
                                              " fields (TUM has 8, KITTI 12, UZH VAMR 6, EuRoC is comma-separated)");
    }
  }
  return Status(Errc::kInvalid, path + ": empty trajectory file (no poses)");
}

Result<Trajectory> readTrajectoryAuto(const std::string& path, const TrajectoryReadOptions& options) {
  TrajectoryFormat format = options.format;
  if (format == TrajectoryFormat::kAuto) {
    Result<TrajectoryFormat> detected = detectTrajectoryFormat(path);
    if (!detected) return detected.status();
    format = *detected;
  }
  switch (format) {
    case TrajectoryFormat::kTum: return readTum(path, options);
    case TrajectoryFormat::kEuroc: return readEurocCsv(path, options);
    case TrajectoryFormat::kKitti: return readKittiPoses(path, options);
    case TrajectoryFormat::kUzhVamr: return readUzhVamrPoses(path, options);
    case TrajectoryFormat::kAuto: break;
  }
  return Status(Errc::kUnsupported, path + ": unknown trajectory format");
}

namespace {

// Shortest text that parses back to the same double.
void appendDouble(std::string* out, double value) {
  char buffer[32];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  if (ec == std::errc()) out->append(buffer, ptr);
}

}  // namespace

Status writeTum(const std::string& path, const Trajectory& trajectory) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return Status(Errc::kIo, path + ": cannot open for writing");
  out << "# timestamp(s) tx ty tz qx qy qz qw\n";
  std::string line;
  for (const StampedPose& pose : trajectory) {
    line = formatNsAsSeconds(pose.t_ns);
    const Eigen::Vector3d& t = pose.T_w_c.translation();
    const Eigen::Quaterniond& q = pose.T_w_c.unitQuaternion();
    for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) {
      line += ' ';
      appendDouble(&line, v);
    }
    line += '\n';
    out << line;
  }
  out.flush();
  if (!out) return Status(Errc::kIo, path + ": write failed");
  return Status::ok();
}

std::ptrdiff_t nearestPoseIndex(const Trajectory& trajectory, std::int64_t t_ns, std::int64_t max_dt_ns) {
  if (trajectory.empty()) return -1;
  std::size_t lo = 0;
  std::size_t hi = trajectory.size();
  while (lo < hi) {  // first pose with t >= t_ns
    const std::size_t mid = lo + (hi - lo) / 2;
    if (trajectory[mid].t_ns < t_ns) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  std::ptrdiff_t best = -1;
  std::int64_t best_dt = max_dt_ns;
  for (std::size_t k : {lo, lo - 1}) {
    if (k >= trajectory.size()) continue;  // lo - 1 wraps when lo == 0
    const std::int64_t dt = trajectory[k].t_ns > t_ns ? trajectory[k].t_ns - t_ns : t_ns - trajectory[k].t_ns;
    if (dt <= best_dt) {
      best_dt = dt;
      best = static_cast<std::ptrdiff_t>(k);
    }
  }
  return best;
}

}  // namespace flyvo::io
