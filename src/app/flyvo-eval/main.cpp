// flyvo-eval: scores an estimated trajectory against ground truth and writes metrics.json,
// errors.csv and plot.png. A thin shell: parse the command line, read both trajectories with
// flyvo::io, run flyvo::eval::evaluate(), write the reports.

#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include "cli.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/eval/eval.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/io/trajectory_io.h"

namespace {

constexpr const char* kUsage =
    "usage: flyvo-eval --estimate FILE --groundtruth FILE --out DIR [options]\n"
    "\n"
    "Scores an estimated camera trajectory against ground truth: ATE, RPE over path lengths\n"
    "and per frame, scale and scale drift. Writes DIR/metrics.json, DIR/errors.csv and\n"
    "DIR/plot.png, and prints a summary.\n"
    "\n"
    "  --estimate FILE         estimated T_w_c (TUM, EuRoC csv, KITTI or UZH VAMR; detected)\n"
    "  --groundtruth FILE      ground truth, same formats\n"
    "  --out DIR               output folder, created if missing\n"
    "  --align MODE            sim3 (default, monocular), se3, posyaw (translation + yaw\n"
    "                          about the ground truth's z axis, for z-up worlds) or none\n"
    "  --align-first N         fit the alignment on the first N matched poses (default all)\n"
    "  --max-dt-ms MS          association tolerance in milliseconds (default 10)\n"
    "  --body-to-cam YAML      ground truth is the body frame (EuRoC): convert it to the camera\n"
    "                          with T_BS from this EuRoC sensor.yaml (T_w_c = T_w_b * T_BS)\n"
    "  --gt-times FILE         times.txt for KITTI ground truth (default: looked up beside it)\n"
    "  --est-times FILE        times.txt for a KITTI estimate\n"
    "  --est-format F          tum, euroc, kitti, vamr or auto (default auto)\n"
    "  --gt-format F           the same for the ground truth\n"
    "  --rpe-lengths L1,L2,..  RPE segment lengths in metres (default 10..50 % of the path)\n"
    "  --rpe-step N            start an RPE segment every N matched poses (default 1)\n"
    "  --scale-segment-m M     stretch length for the scale drift (default path / 4)\n"
    "  --min-matches N         fewer matched poses is an error (default 10)\n"
    "  --help                  this text\n"
    "\n"
    "Exit status: 0 success, 1 evaluation or file error, 2 bad command line.\n";

struct Args {
  std::string estimate;
  std::string groundtruth;
  std::string out;
  std::string body_to_cam;
  flyvo::io::TrajectoryReadOptions est_read;
  flyvo::io::TrajectoryReadOptions gt_read;
  flyvo::eval::EvalOptions eval;
};

int usageError(const std::string& message) {
  std::fprintf(stderr, "flyvo-eval: %s\n(run flyvo-eval --help for the options)\n", message.c_str());
  return 2;
}

int failure(const flyvo::Status& status) {
  std::fprintf(stderr, "flyvo-eval: %s\n", status.toString().c_str());
  return 1;
}

flyvo::Result<flyvo::io::TrajectoryFormat> parseFormat(std::string_view name) {
  using flyvo::io::TrajectoryFormat;
  if (name == "auto") return TrajectoryFormat::kAuto;
  if (name == "tum") return TrajectoryFormat::kTum;
  if (name == "euroc") return TrajectoryFormat::kEuroc;
  if (name == "kitti") return TrajectoryFormat::kKitti;
  if (name == "vamr") return TrajectoryFormat::kUzhVamr;
  return flyvo::Status(flyvo::Errc::kInvalid, "unknown trajectory format '" + std::string(name) +
                                                  "' (expected auto, tum, euroc, kitti or vamr)");
}

// Returns 0 when parsed, else the exit code; *help is set for --help.
int parseArgs(int argc, char** argv, Args* args, bool* help) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view flag = argv[i];
    if (flyvo::app::isHelp(flag)) {
      *help = true;
      return 0;
    }
    if (i + 1 >= argc) return usageError(std::string(flag) + " needs a value");
    const std::string value = argv[++i];
    auto badNumber = [&](const char* what) {
      return usageError(std::string(flag) + ": '" + value + "' is not " + what);
    };
    if (flyvo::app::setTextFlag(
            flag, value,
            {{"--estimate", &args->estimate}, {"--groundtruth", &args->groundtruth}, {"--out", &args->out}})) {
      continue;
    }
    if (flag == "--align") {
      flyvo::Result<flyvo::eval::AlignMode> mode = flyvo::eval::parseAlignMode(value);
      if (!mode) return usageError("--align: " + mode.status().message());
      args->eval.alignment.mode = *mode;
    } else if (flag == "--align-first") {
      std::int64_t n = 0;
      if (!flyvo::io::parseInt64(value, &n) || n < 1 || n > 100'000'000) {
        return badNumber("a pose count >= 1");
      }
      args->eval.alignment.first_n = static_cast<int>(n);
    } else if (flag == "--max-dt-ms") {
      double ms = 0.0;
      if (!flyvo::io::parseDouble(value, &ms) || !(ms >= 0.0) || ms > 1e9) {
        return badNumber("a tolerance in ms >= 0");
      }
      args->eval.association.max_dt_ns = static_cast<std::int64_t>(ms * 1e6 + 0.5);
    } else if (flag == "--body-to-cam") {
      args->body_to_cam = value;
    } else if (flag == "--gt-times") {
      args->gt_read.kitti_times_path = value;
    } else if (flag == "--est-times") {
      args->est_read.kitti_times_path = value;
    } else if (flag == "--est-format" || flag == "--gt-format") {
      flyvo::Result<flyvo::io::TrajectoryFormat> f = parseFormat(value);
      if (!f) return usageError(std::string(flag) + ": " + f.status().message());
      (flag == "--est-format" ? args->est_read : args->gt_read).format = *f;
    } else if (flag == "--rpe-lengths") {
      std::vector<std::string_view> fields;
      flyvo::io::splitFields(value, &fields);
      args->eval.rpe_lengths_m.clear();
      for (std::string_view f : fields) {
        double len = 0.0;
        if (!flyvo::io::parseDouble(f, &len) || !(len > 0.0)) {
          return usageError("--rpe-lengths: '" + std::string(f) + "' is not a length in metres > 0");
        }
        args->eval.rpe_lengths_m.push_back(len);
      }
      if (args->eval.rpe_lengths_m.empty()) return badNumber("a list of lengths");
    } else if (flag == "--rpe-step") {
      std::int64_t n = 0;
      if (!flyvo::io::parseInt64(value, &n) || n < 1 || n > 1'000'000) return badNumber("a step >= 1");
      args->eval.rpe_step = static_cast<int>(n);
    } else if (flag == "--scale-segment-m") {
      double m = 0.0;
      if (!flyvo::io::parseDouble(value, &m) || !(m > 0.0)) return badNumber("a length in metres > 0");
      args->eval.scale_segment_m = m;
    } else if (flag == "--min-matches") {
      std::int64_t n = 0;
      if (!flyvo::io::parseInt64(value, &n) || n < 2 || n > 100'000'000) return badNumber("a count >= 2");
      args->eval.min_matches = static_cast<int>(n);
    } else {
      return usageError("unknown option '" + std::string(flag) + "'");
    }
  }
  if (args->estimate.empty()) return usageError("--estimate is required");
  if (args->groundtruth.empty()) return usageError("--groundtruth is required");
  if (args->out.empty()) return usageError("--out is required");
  return 0;
}

flyvo::Result<flyvo::Trajectory> readTrajectory(const std::string& path,
                                                const flyvo::io::TrajectoryReadOptions& options, const char* role) {
  flyvo::Result<flyvo::io::TrajectoryFormat> format = options.format == flyvo::io::TrajectoryFormat::kAuto
                                                          ? flyvo::io::detectTrajectoryFormat(path)
                                                          : flyvo::Result<flyvo::io::TrajectoryFormat>(options.format);
  if (!format) return format.status();
  flyvo::io::TrajectoryReadOptions opt = options;
  opt.format = *format;
  flyvo::Result<flyvo::Trajectory> traj = flyvo::io::readTrajectoryAuto(path, opt);
  if (traj) {
    std::printf("%s: %s, %zu poses (%s)\n", role, path.c_str(), traj->size(), flyvo::io::trajectoryFormatName(*format));
  }
  return traj;
}

}  // namespace

namespace {

int runTool(int argc, char** argv) {
  Args args;
  bool help = false;
  if (const int rc = parseArgs(argc, argv, &args, &help); rc != 0) return rc;
  if (help) {
    std::fputs(kUsage, stdout);
    return 0;
  }

  if (!args.body_to_cam.empty()) {
    flyvo::Result<flyvo::CameraCalibration> calib = flyvo::loadEurocSensorYaml(args.body_to_cam);
    if (!calib) return failure(calib.status());
    if (!calib->has_T_imu_cam) {
      return failure({flyvo::Errc::kInvalid, args.body_to_cam + ": no T_BS (camera in body frame) in the file"});
    }
    args.gt_read.T_imu_cam = calib->T_imu_cam;
  }

  flyvo::Result<flyvo::Trajectory> est = readTrajectory(args.estimate, args.est_read, "estimate");
  if (!est) return failure(est.status());
  flyvo::Result<flyvo::Trajectory> gt = readTrajectory(args.groundtruth, args.gt_read, "ground truth");
  if (!gt) return failure(gt.status());
  std::printf("align %s%s, max dt %.3f ms%s\n", flyvo::eval::alignModeName(args.eval.alignment.mode),
              args.eval.alignment.first_n > 0
                  ? (" on the first " + std::to_string(args.eval.alignment.first_n) + " poses").c_str()
                  : "",
              static_cast<double>(args.eval.association.max_dt_ns) * 1e-6,
              args.body_to_cam.empty() ? "" : (", ground truth body->camera from " + args.body_to_cam).c_str());

  flyvo::Result<flyvo::eval::Metrics> metrics = flyvo::eval::evaluate(*est, *gt, args.eval);
  if (!metrics) return failure(metrics.status());

  if (flyvo::Status s = flyvo::eval::writeReports(*metrics, args.out); !s) return failure(s);
  std::printf("\n%s\n\nwrote metrics.json, errors.csv and plot.png in %s\n", flyvo::eval::summary(*metrics).c_str(),
              args.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return flyvo::app::runMain("flyvo-eval", argc, argv, runTool); }
