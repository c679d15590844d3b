// The readers of each dataset layout openDataset() knows (see flyvo/hal/replay/dataset.h).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "dataset_reader.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/io/text_parse.h"

namespace flyvo::hal {

namespace {
// "<t> <image file>" lines: rgb.txt always in seconds; an image list in ns (integer) or seconds.
constexpr FrameListFormat kSecondsList{FrameListTime::kSeconds, "'<timestamp> <image file>'", "is not a number"};
constexpr FrameListFormat kTimeList{FrameListTime::kNsOrSeconds, "'<timestamp> <image file>'", "is not a number"};
}  // namespace

// ---- EuRoC / ASL --------------------------------------------------------------------------

Status openEuroc(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  const fs::path mav0 = root / "mav0";
  const fs::path cam = mav0 / options.euroc_camera;
  const std::string csv = (cam / "data.csv").string();
  if (!isFile(csv)) return Status(Errc::kNotFound, csv + ": camera frame list is missing");
  constexpr FrameListFormat kCsv{FrameListTime::kNs, "'<timestamp ns>,<file name>'",
                                 "is not an integer number of nanoseconds"};
  if (Status s = readFrameList(csv, cam / "data", kCsv, d); !s) return s;

  if (options.camera_yaml_path.empty()) {
    const std::string yaml = (cam / "sensor.yaml").string();
    Result<CameraCalibration> calib = loadEurocSensorYaml(yaml);
    if (!calib) return calib.status();
    useCalibration(*calib, yaml, d);
  } else if (Status s = loadFlyvoCameraYaml(options.camera_yaml_path, d); !s) {
    return s;
  }

  // Ground truth, in the documented order. An ASL sensor.yaml beside data.csv gives the
  // tracked frame in the body (identity for state_groundtruth_estimate0, the marker for vicon0).
  const bool is_body = groundTruthIsBody(options, true);
  std::string gt_path = options.groundtruth_path;
  SE3 T_b_s;
  if (gt_path.empty()) {
    for (const char* sensor : {"state_groundtruth_estimate0", "vicon0"}) {
      const fs::path candidate = mav0 / sensor / "data.csv";
      if (!isFile(candidate)) continue;
      gt_path = candidate.string();
      const fs::path sensor_yaml = mav0 / sensor / "sensor.yaml";
      if (isFile(sensor_yaml)) {
        Result<SE3> tbs = readSensorTbs(sensor_yaml.string());
        if (!tbs) return prefixed(tbs.status(), "ground truth: ");
        T_b_s = *tbs;
      }
      break;
    }
  }
  if (gt_path.empty() && isDir(root / "groundtruth")) {
    std::vector<std::string> csvs;
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(root / "groundtruth", ec)) {
      if (e.is_regular_file() && e.path().extension() == ".csv") csvs.push_back(e.path().string());
    }
    std::sort(csvs.begin(), csvs.end());
    if (!csvs.empty()) {
      gt_path = csvs.front();
      if (csvs.size() > 1) {
        d->warnings.push_back("ground truth: " + std::to_string(csvs.size()) + " csv files in " +
                              (root / "groundtruth").string() + ", using " + gt_path);
      }
    }
  }
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no ground truth found");
    return Status::ok();
  }
  // T_w_c = T_w_s * T_s_b * T_imu_cam, where s is the tracked frame the file gives.
  return loadGroundTruth(gt_path, is_body, T_b_s.inverse() * d->T_imu_cam, d);
}

// ---- TUM RGB-D ----------------------------------------------------------------------------

Status openTum(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  if (Status s = readFrameList((root / "rgb.txt").string(), root, kSecondsList, d); !s) return s;
  const std::string yaml =
      options.camera_yaml_path.empty() ? (root / "camera.yaml").string() : options.camera_yaml_path;
  if (!isFile(yaml)) {
    return Status(Errc::kNotFound, yaml +
                                       ": TUM folders have no standard calibration; put a flyvo camera.yaml "
                                       "there or set DatasetOptions.camera_yaml_path");
  }
  if (Status s = loadFlyvoCameraYaml(yaml, d); !s) return s;
  std::string gt_path = options.groundtruth_path;
  if (gt_path.empty() && isFile(root / "groundtruth.txt")) gt_path = (root / "groundtruth.txt").string();
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no groundtruth.txt");
    return Status::ok();
  }
  return loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_imu_cam, d);
}

// ---- KITTI odometry -----------------------------------------------------------------------
Status openKitti(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  const std::string times = (root / "times.txt").string();
  Result<io::TextFile> file = io::readTextFile(times);
  if (!file) return file.status();
  if (file->data.empty()) return Status(Errc::kInvalid, times + ": empty (no frame timestamps)");
  const fs::path images = root / options.kitti_image_folder;
  char name[32];
  for (std::size_t i = 0; i < file->data.size(); ++i) {
    const io::TextLine& line = file->data[i];
    std::int64_t t_ns = 0;
    if (!io::parseSecondsToNs(line.text, &t_ns)) {
      return Status(Errc::kCorrupt, io::where(times, line.number) + ": '" + line.text + "' is not a number of seconds");
    }
    std::snprintf(name, sizeof(name), "%06zu.png", i);
    if (Status s = appendFrame(d, times, line.number, t_ns, (images / name).string()); !s) return s;
  }
  trimToExistingImages(d, times);

  if (options.camera_yaml_path.empty()) {
    const std::string calib = (root / "calib.txt").string();
    // image_0 -> P0, image_1 -> P1, ...
    const std::string& folder = options.kitti_image_folder;
    std::string line_name = "P0";
    if (!folder.empty()) line_name[1] = folder.back();
    int width = 0;
    int height = 0;
    std::string which;
    if (Status s = firstImageSize(*d, &width, &height, &which); !s) return s;
    Result<CameraModel> camera = loadKittiCalib(calib, line_name, width, height);
    if (!camera) return camera.status();
    d->camera = *camera;
    d->calibration_path = calib;
  } else if (Status s = loadFlyvoCameraYaml(options.camera_yaml_path, d); !s) {
    return s;
  }

  std::string gt_path = options.groundtruth_path;
  if (gt_path.empty() && isDir(root / "poses")) {
    std::vector<std::string> txts;
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(root / "poses", ec)) {
      if (e.is_regular_file() && e.path().extension() == ".txt") txts.push_back(e.path().string());
    }
    if (txts.size() == 1) {
      gt_path = txts.front();
    } else if (isFile(root / "poses" / (root.filename().string() + ".txt"))) {
      gt_path = (root / "poses" / (root.filename().string() + ".txt")).string();
    } else if (!txts.empty()) {
      d->warnings.push_back((root / "poses").string() + ": several pose files and none named after the folder");
    }
  }
  if (gt_path.empty()) {
    const fs::path official = root.parent_path().parent_path() / "poses" / (root.filename().string() + ".txt");
    if (isFile(official)) gt_path = official.string();
  }
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no KITTI poses found");
    return Status::ok();
  }
  io::TrajectoryReadOptions read;
  read.kitti_times_path = times;
  if (Status s = loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_imu_cam, d, read); !s) return s;
  trimGroundTruth(d);
  return Status::ok();
}

// ---- UZH VAMR -----------------------------------------------------------------------------

Status openUzhVamr(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  if (!(options.uzh_rate_hz > 0.0) || !std::isfinite(options.uzh_rate_hz)) {
    return Status(Errc::kInvalid,
                  "DatasetOptions.uzh_rate_hz: must be > 0, got " + std::to_string(options.uzh_rate_hz));
  }
  const fs::path images = root / "images";
  // The highest img_NNNN.jpg present sets the length; gaps below it are kept and reported.
  int last = 0;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(images, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() < 9 || name.rfind("img_", 0) != 0 || e.path().extension() != ".jpg") continue;
    int index = 0;
    const char* first = name.data() + 4;
    const char* end = name.data() + name.size() - 4;
    const auto [ptr, err] = std::from_chars(first, end, index);
    if (err == std::errc() && ptr == end) last = std::max(last, index);
  }
  if (ec) return Status(Errc::kIo, images.string() + ": cannot list folder: " + ec.message());
  if (last == 0) return Status(Errc::kNotFound, images.string() + ": no img_NNNN.jpg images");
  const double period_ns = 1e9 / options.uzh_rate_hz;
  char name[32];
  for (int i = 1; i <= last; ++i) {
    std::snprintf(name, sizeof(name), "img_%04d.jpg", i);
    d->frames.push_back({std::llround(static_cast<double>(i - 1) * period_ns), (images / name).string()});
  }
  d->rate_hz = options.uzh_rate_hz;
  d->warnings.push_back(root.string() + ": UZH VAMR has no timestamps; image i is at (i-1)/" +
                        std::to_string(options.uzh_rate_hz) + " s");

  if (options.camera_yaml_path.empty()) {
    int width = 0;
    int height = 0;
    std::string which;
    if (Status s = firstImageSize(*d, &width, &height, &which); !s) return s;
    Result<CameraModel> camera = loadUzhCalib((root / "K.txt").string(), (root / "D.txt").string(), width, height);
    if (!camera) return camera.status();
    d->camera = *camera;
    d->calibration_path = (root / "K.txt").string();
  } else if (Status s = loadFlyvoCameraYaml(options.camera_yaml_path, d); !s) {
    return s;
  }

  std::string gt_path = options.groundtruth_path;
  if (gt_path.empty() && isFile(root / "poses.txt")) gt_path = (root / "poses.txt").string();
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no poses.txt");
    return Status::ok();
  }
  io::TrajectoryReadOptions read;
  read.vamr_rate_hz = options.uzh_rate_hz;
  if (Status s = loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_imu_cam, d, read); !s) return s;
  trimGroundTruth(d);
  return Status::ok();
}

// ---- TUM monoVO ---------------------------------------------------------------------------

Status openTumMono(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  const fs::path images = root / "images";
  if (!isDir(images)) {
    if (isFile(root / "images.zip")) {
      return Status(Errc::kNotFound, images.string() +
                                         ": missing; the sequence ships its images in images.zip: "
                                         "unzip it into images/ first");
    }
    return Status(Errc::kNotFound, images.string() + ": missing (TUM monoVO keeps its frames in images/)");
  }
  const std::string times = (root / "times.txt").string();
  Result<io::TextFile> file = io::readTextFile(times);
  if (!file) return file.status();
  if (file->data.empty()) return Status(Errc::kInvalid, times + ": empty (no frames)");
  // "<id> <t_s> [<exposure_ms>]"; the image is images/<id>.jpg (the release) or .png.
  std::string ext;
  std::vector<std::string_view> fields;
  for (const io::TextLine& line : file->data) {
    io::splitFields(line.text, &fields);
    if (fields.size() < 2) {
      return Status(Errc::kCorrupt, io::where(times, line.number) +
                                        ": expected '<image id> <timestamp s> "
                                        "[<exposure ms>]', found " +
                                        std::to_string(fields.size()) + " field(s)");
    }
    std::int64_t t_ns = 0;
    if (!io::parseSecondsToNs(fields[1], &t_ns)) {
      return Status(Errc::kCorrupt, io::where(times, line.number) + ": timestamp '" + std::string(fields[1]) +
                                        "' is not a number of seconds");
    }
    const std::string id(fields[0]);
    if (ext.empty()) {
      for (const char* candidate : {".jpg", ".png"}) {
        if (isFile(images / (id + candidate))) ext = candidate;
      }
    }
    if (Status st = appendFrame(d, times, line.number, t_ns, (images / (id + (ext.empty() ? ".jpg" : ext))).string());
        !st) {
      return st;
    }
  }
  if (ext.empty()) {
    return Status(Errc::kNotFound, images.string() + ": none of the images listed in " + times +
                                       " exists (looked for <id>.jpg and <id>.png)");
  }
  // Frames listed before the first image's extension was known got .jpg: redo them.
  for (DatasetFrame& f : d->frames) {
    if (isFile(f.image_path)) continue;
    fs::path p(f.image_path);
    p.replace_extension(ext);
    f.image_path = p.string();
  }
  trimToExistingImages(d, times);

  if (options.camera_yaml_path.empty()) {
    Result<CameraModel> camera = loadTumMonoCamera((root / "camera.txt").string());
    if (!camera) return camera.status();
    d->camera = *camera;
    d->calibration_path = (root / "camera.txt").string();
  } else if (Status st = loadFlyvoCameraYaml(options.camera_yaml_path, d); !st) {
    return st;
  }
  if (isFile(root / "pcalib.txt") || isFile(root / "vignette.png")) {
    d->warnings.push_back(root.string() + ": pcalib.txt / vignette.png (photometric calibration) are not used");
  }
  // The release's ground truth covers only the first and last stretch of each sequence (the
  // loop); finish() reports how many frames it spans.
  std::string gt_path = options.groundtruth_path;
  for (const char* name : {"groundtruthSync.txt", "groundtruth.txt"}) {
    if (gt_path.empty() && isFile(root / name)) gt_path = (root / name).string();
  }
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no groundtruthSync.txt or groundtruth.txt");
    return Status::ok();
  }
  return loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_imu_cam, d);
}

// ---- plain image list ---------------------------------------------------------------------

Status openImageList(const fs::path& list, const DatasetOptions& options, Dataset* d) {
  const fs::path base = list.parent_path();
  if (Status s = readFrameList(list.string(), base, kTimeList, d); !s) return s;
  const std::string yaml =
      options.camera_yaml_path.empty() ? (base / "camera.yaml").string() : options.camera_yaml_path;
  if (!isFile(yaml)) {
    return Status(Errc::kNotFound, yaml +
                                       ": an image list needs a flyvo camera YAML beside it (camera.yaml) "
                                       "or DatasetOptions.camera_yaml_path");
  }
  if (Status s = loadFlyvoCameraYaml(yaml, d); !s) return s;
  if (options.groundtruth_path.empty()) {
    d->warnings.push_back(list.string() + ": no ground truth given");
    return Status::ok();
  }
  return loadGroundTruth(options.groundtruth_path, groundTruthIsBody(options, false), d->T_imu_cam, d);
}

}  // namespace flyvo::hal
