#include "flyvo/hal/replay/dataset.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flyvo/camera/calibration.h"
#include "flyvo/io/text_parse.h"
#include "flyvo/io/trajectory_io.h"

namespace flyvo::hal {

namespace fs = std::filesystem;

const char* datasetFormatName(DatasetFormat format) {
  switch (format) {
    case DatasetFormat::kEuroc: return "EuRoC/ASL";
    case DatasetFormat::kTum: return "TUM RGB-D";
    case DatasetFormat::kTumMono: return "TUM monoVO";
    case DatasetFormat::kKitti: return "KITTI odometry";
    case DatasetFormat::kImageList: return "image list";
    case DatasetFormat::kUzhVamr: return "UZH VAMR";
  }
  return "unknown";
}

namespace {

bool isFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

bool isDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

// Decodes an image as 8-bit grey; OpenCV throws on some malformed files, so nothing escapes.
Status decodeGray(const std::string& path, cv::Mat* out) {
  if (!isFile(path)) return Status(Errc::kNotFound, path + ": image file is missing");
  try {
    *out = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return Status(Errc::kCorrupt, path + ": cannot decode image: " + e.msg);
  }
  if (out->empty()) return Status(Errc::kCorrupt, path + ": cannot decode image (corrupt or not an image)");
  if (out->type() != CV_8UC1) return Status(Errc::kCorrupt, path + ": decoded image is not 8-bit grey");
  return Status::ok();
}

Status prefixed(const Status& s, const std::string& prefix) { return Status(s.code(), prefix + s.message()); }

// The T_BS of an ASL sensor.yaml (ground-truth or vicon sensor): the sensor frame in the body.
Result<SE3> readSensorTbs(const std::string& path) {
  try {
    cv::FileStorage fs_yaml(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
    if (!fs_yaml.isOpened()) return Status(Errc::kIo, path + ": cannot open for reading");
    const cv::FileNode node = fs_yaml["T_BS"];
    if (node.isNone()) return SE3();
    const cv::FileNode data = node.isMap() ? node["data"] : node;
    if (!data.isSeq() || data.size() != 16) {
      return Status(Errc::kCorrupt, path + ": key 'T_BS' must hold 16 numbers (data: [...])");
    }
    Eigen::Matrix4d T;
    for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = data[k].real();
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-3) {
      return Status(Errc::kInvalid, path + ": key 'T_BS' is not a rigid transform");
    }
    return SE3(T);
  } catch (const cv::Exception& e) {
    return Status(Errc::kCorrupt, path + ": not valid YAML: " + e.msg);
  }
}

// Frames must be strictly increasing in time; `line` names where in `path` the frame came from.
Status appendFrame(Dataset* d, const std::string& path, int line, std::int64_t t_ns, std::string image_path) {
  if (!d->frames.empty() && t_ns <= d->frames.back().t_ns) {
    return Status(Errc::kInvalid, io::where(path, line) + ": timestamp " + io::formatNsAsSeconds(t_ns) +
                                      " s is not after the previous frame's (" +
                                      io::formatNsAsSeconds(d->frames.back().t_ns) + " s): timestamps must increase");
  }
  d->frames.push_back({t_ns, std::move(image_path)});
  return Status::ok();
}

// "<t> <file>" lines (rgb.txt, image lists, EuRoC data.csv). Integer t is ns unless
// seconds_always; a decimal t is seconds. Relative files are taken from base.
Status readFrameList(const std::string& path, const fs::path& base, bool seconds_always, Dataset* d) {
  Result<io::TextFile> file = io::readTextFile(path);
  if (!file) return file.status();
  if (file->data.empty()) return Status(Errc::kInvalid, path + ": empty frame list (no frames)");
  std::vector<std::string_view> fields;
  for (const io::TextLine& line : file->data) {
    io::splitFields(line.text, &fields);
    if (fields.size() < 2 || fields[1].empty()) {
      return Status(Errc::kCorrupt, io::where(path, line.number) + ": expected '<timestamp> <image file>', found " +
                                        std::to_string(fields.size()) + " field(s)");
    }
    std::int64_t t_ns = 0;
    const bool is_integer = fields[0].find_first_of(".eE") == std::string_view::npos;
    const bool ok = (is_integer && !seconds_always) ? io::parseInt64(fields[0], &t_ns)
                                                     : io::parseSecondsToNs(fields[0], &t_ns);
    if (!ok) {
      return Status(Errc::kCorrupt, io::where(path, line.number) + ": timestamp '" + std::string(fields[0]) +
                                        "' is not a number");
    }
    const fs::path image{std::string(fields[1])};
    const std::string image_path = image.is_absolute() ? image.string() : (base / image).string();
    if (Status s = appendFrame(d, path, line.number, t_ns, image_path); !s) return s;
  }
  return Status::ok();
}

// flyvo's camera YAML; an EuRoC/Kalibr sensor.yaml is accepted too, since that is what most
// recordings come with. The error reported is the flyvo loader's (the documented format).
Status loadFlyvoCameraYaml(const std::string& path, Dataset* d) {
  Result<CameraCalibration> calib = loadCameraYaml(path);
  if (!calib) {
    Result<CameraCalibration> euroc = loadEurocSensorYaml(path);
    if (!euroc) return calib.status();
    calib = std::move(euroc);
  }
  d->camera = calib->camera;
  if (calib->has_T_B_C) d->T_b_c = calib->T_B_C;
  if (calib->rate_hz > 0.0) d->rate_hz = calib->rate_hz;
  d->calibration_path = path;
  return Status::ok();
}

// Reads ground truth with the format detected from the file, converting body poses.
Status loadGroundTruth(const std::string& path, bool is_body, const SE3& T_b_c, Dataset* d,
                       const io::TrajectoryReadOptions& base_options = {}) {
  io::TrajectoryReadOptions options = base_options;
  if (is_body) options.T_b_c = T_b_c;
  Result<Trajectory> gt = io::readTrajectoryAuto(path, options);
  if (!gt) return prefixed(gt.status(), "ground truth: ");
  d->groundtruth = std::move(*gt);
  d->groundtruth_path = path;
  return Status::ok();
}

bool groundTruthIsBody(const DatasetOptions& options, bool format_default_is_body) {
  switch (options.groundtruth_frame) {
    case GroundTruthFrame::kBody: return true;
    case GroundTruthFrame::kCamera: return false;
    case GroundTruthFrame::kFormatDefault: break;
  }
  return format_default_is_body;
}

// ---- EuRoC / ASL --------------------------------------------------------------------------

Status openEuroc(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  const fs::path mav0 = root / "mav0";
  const fs::path cam = mav0 / options.euroc_camera;
  const std::string csv = (cam / "data.csv").string();
  if (!isFile(csv)) return Status(Errc::kNotFound, csv + ": camera frame list is missing");
  Result<io::TextFile> file = io::readTextFile(csv);
  if (!file) return file.status();
  if (file->data.empty()) return Status(Errc::kInvalid, csv + ": empty frame list (no frames)");
  std::vector<std::string_view> fields;
  for (const io::TextLine& line : file->data) {
    io::splitFields(line.text, &fields);
    std::int64_t t_ns = 0;
    if (fields.size() < 2 || fields[1].empty()) {
      return Status(Errc::kCorrupt, io::where(csv, line.number) + ": expected '<timestamp ns>,<file name>', found " +
                                        std::to_string(fields.size()) + " field(s)");
    }
    if (!io::parseInt64(fields[0], &t_ns)) {
      return Status(Errc::kCorrupt, io::where(csv, line.number) + ": timestamp '" + std::string(fields[0]) +
                                        "' is not an integer number of nanoseconds");
    }
    if (Status s = appendFrame(d, csv, line.number, t_ns, (cam / "data" / std::string(fields[1])).string()); !s) {
      return s;
    }
  }

  if (options.camera_yaml_path.empty()) {
    const std::string yaml = (cam / "sensor.yaml").string();
    Result<CameraCalibration> calib = loadEurocSensorYaml(yaml);
    if (!calib) return calib.status();
    d->camera = calib->camera;
    if (calib->has_T_B_C) d->T_b_c = calib->T_B_C;
    if (calib->rate_hz > 0.0) d->rate_hz = calib->rate_hz;
    d->calibration_path = yaml;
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
  // T_w_c = T_w_s * T_s_b * T_b_c, where s is the tracked frame the file gives.
  return loadGroundTruth(gt_path, is_body, T_b_s.inverse() * d->T_b_c, d);
}

// ---- TUM RGB-D ----------------------------------------------------------------------------

Status openTum(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  if (Status s = readFrameList((root / "rgb.txt").string(), root, true, d); !s) return s;
  const std::string yaml = options.camera_yaml_path.empty() ? (root / "camera.yaml").string() : options.camera_yaml_path;
  if (!isFile(yaml)) {
    return Status(Errc::kNotFound, yaml + ": TUM folders have no standard calibration; put a flyvo camera.yaml "
                                          "there or set DatasetOptions.camera_yaml_path");
  }
  if (Status s = loadFlyvoCameraYaml(yaml, d); !s) return s;
  std::string gt_path = options.groundtruth_path;
  if (gt_path.empty() && isFile(root / "groundtruth.txt")) gt_path = (root / "groundtruth.txt").string();
  if (gt_path.empty()) {
    d->warnings.push_back(root.string() + ": no groundtruth.txt");
    return Status::ok();
  }
  return loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_b_c, d);
}

// ---- KITTI odometry -----------------------------------------------------------------------

// Image size of the first image that exists: KITTI and UZH calibrations do not give one.
Status firstImageSize(const Dataset& d, int* width, int* height, std::string* which) {
  for (const DatasetFrame& f : d.frames) {
    if (!isFile(f.image_path)) continue;
    cv::Mat image;
    if (Status s = decodeGray(f.image_path, &image); !s) return s;
    *width = image.cols;
    *height = image.rows;
    *which = f.image_path;
    return Status::ok();
  }
  return Status(Errc::kNotFound, d.root + ": none of the " + std::to_string(d.frames.size()) + " images exists");
}

// Drops frames after the last image that exists (a sequence excerpt), keeping gaps inside.
void trimToExistingImages(Dataset* d, const std::string& list_name) {
  std::size_t last = d->frames.size();
  while (last > 0 && !isFile(d->frames[last - 1].image_path)) --last;
  if (last < d->frames.size() && last > 0) {
    d->warnings.push_back(list_name + " lists " + std::to_string(d->frames.size()) + " frames, images exist up to " +
                          std::to_string(last) + ": using the first " + std::to_string(last));
    d->frames.resize(last);
  }
}

// Per-frame ground truth (KITTI, UZH) has one pose per listed frame: keep those with images.
void trimGroundTruth(Dataset* d) {
  if (d->groundtruth.size() > d->frames.size()) {
    d->warnings.push_back("ground truth: " + d->groundtruth_path + " has " + std::to_string(d->groundtruth.size()) +
                          " poses; kept the " + std::to_string(d->frames.size()) + " that have images");
    d->groundtruth.resize(d->frames.size());
  }
}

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
  if (Status s = loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_b_c, d, read); !s) return s;
  trimGroundTruth(d);
  return Status::ok();
}

// ---- UZH VAMR -----------------------------------------------------------------------------

Status openUzhVamr(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  if (!(options.uzh_rate_hz > 0.0) || !std::isfinite(options.uzh_rate_hz)) {
    return Status(Errc::kInvalid, "DatasetOptions.uzh_rate_hz: must be > 0, got " + std::to_string(options.uzh_rate_hz));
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
    Result<CameraModel> camera =
        loadUzhCalib((root / "K.txt").string(), (root / "D.txt").string(), width, height);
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
  if (Status s = loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_b_c, d, read); !s) return s;
  trimGroundTruth(d);
  return Status::ok();
}

// ---- TUM monoVO ---------------------------------------------------------------------------

Status openTumMono(const fs::path& root, const DatasetOptions& options, Dataset* d) {
  const fs::path images = root / "images";
  if (!isDir(images)) {
    if (isFile(root / "images.zip")) {
      return Status(Errc::kNotFound, images.string() + ": missing; the sequence ships its images in images.zip: "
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
      return Status(Errc::kCorrupt, io::where(times, line.number) + ": expected '<image id> <timestamp s> "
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
  return loadGroundTruth(gt_path, groundTruthIsBody(options, false), d->T_b_c, d);
}

// ---- plain image list ---------------------------------------------------------------------

Status openImageList(const fs::path& list, const DatasetOptions& options, Dataset* d) {
  const fs::path base = list.parent_path();
  if (Status s = readFrameList(list.string(), base, false, d); !s) return s;
  const std::string yaml = options.camera_yaml_path.empty() ? (base / "camera.yaml").string() : options.camera_yaml_path;
  if (!isFile(yaml)) {
    return Status(Errc::kNotFound, yaml + ": an image list needs a flyvo camera YAML beside it (camera.yaml) "
                                          "or DatasetOptions.camera_yaml_path");
  }
  if (Status s = loadFlyvoCameraYaml(yaml, d); !s) return s;
  if (options.groundtruth_path.empty()) {
    d->warnings.push_back(list.string() + ": no ground truth given");
    return Status::ok();
  }
  return loadGroundTruth(options.groundtruth_path, groundTruthIsBody(options, false), d->T_b_c, d);
}

double medianRate(const std::vector<DatasetFrame>& frames) {
  if (frames.size() < 2) return 0.0;
  std::vector<std::int64_t> dt;
  dt.reserve(frames.size() - 1);
  for (std::size_t i = 1; i < frames.size(); ++i) dt.push_back(frames[i].t_ns - frames[i - 1].t_ns);
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const std::int64_t median = dt[dt.size() / 2];
  return median > 0 ? 1e9 / static_cast<double>(median) : 0.0;
}

// Checks that apply to every layout, after it is read.
Status finish(Dataset* d) {
  if (d->frames.empty()) return Status(Errc::kInvalid, d->root + ": dataset has no frames");
  if (Status s = d->camera.validate(); !s) return prefixed(s, d->calibration_path + ": ");
  // The calibration must be for these images: compare with the first image that exists.
  int width = 0;
  int height = 0;
  std::string which;
  if (Status s = firstImageSize(*d, &width, &height, &which); !s) return s;
  if (Status s = checkImageSize(d->camera, width, height, which); !s) {
    return prefixed(s, "calibration " + d->calibration_path + " does not fit the images: ");
  }
  std::size_t missing = 0;
  std::string first_missing;
  for (const DatasetFrame& f : d->frames) {
    if (isFile(f.image_path)) continue;
    if (missing++ == 0) first_missing = f.image_path;
  }
  if (missing > 0) {
    d->warnings.push_back(std::to_string(missing) + " of " + std::to_string(d->frames.size()) +
                          " images are missing, the first is " + first_missing);
  }
  if (!(d->rate_hz > 0.0)) d->rate_hz = medianRate(d->frames);
  if (!d->groundtruth.empty()) {
    std::size_t covered = 0;
    for (const DatasetFrame& f : d->frames) {
      if (f.t_ns >= d->groundtruth.front().t_ns && f.t_ns <= d->groundtruth.back().t_ns) ++covered;
    }
    if (covered < d->frames.size()) {
      d->warnings.push_back("ground truth: " + d->groundtruth_path + " spans " + std::to_string(covered) + " of " +
                            std::to_string(d->frames.size()) + " frames");
    }
  }
  return Status::ok();
}

}  // namespace

Result<Dataset> openDataset(const std::string& path, const DatasetOptions& options) {
  std::error_code ec;
  if (path.empty()) return Status(Errc::kInvalid, "openDataset: empty path");
  if (!fs::exists(path, ec)) return Status(Errc::kNotFound, path + ": no such dataset folder or file");
  fs::path root(path);
  while (root.has_relative_path() && root.filename().empty()) root = root.parent_path();  // trailing '/'
  Dataset d;
  Status status;
  if (isFile(root)) {
    d.format = DatasetFormat::kImageList;
    d.root = root.parent_path().string();
    status = openImageList(root, options, &d);
  } else {
    if (root.filename() == "mav0") root = root.parent_path();
    d.root = root.string();
    if (isFile(root / "mav0" / options.euroc_camera / "data.csv")) {
      d.format = DatasetFormat::kEuroc;
      status = openEuroc(root, options, &d);
    } else if (isFile(root / "rgb.txt")) {
      d.format = DatasetFormat::kTum;
      status = openTum(root, options, &d);
    } else if (isFile(root / "times.txt") && isFile(root / "camera.txt")) {
      d.format = DatasetFormat::kTumMono;
      status = openTumMono(root, options, &d);
    } else if (isFile(root / "times.txt") && isDir(root / options.kitti_image_folder)) {
      d.format = DatasetFormat::kKitti;
      status = openKitti(root, options, &d);
    } else if (isDir(root / "images") && isFile(root / "K.txt")) {
      d.format = DatasetFormat::kUzhVamr;
      status = openUzhVamr(root, options, &d);
    } else {
      return Status(Errc::kUnsupported,
                    path + ": not a dataset flyvo knows (looked for mav0/" + options.euroc_camera +
                        "/data.csv, rgb.txt, times.txt + camera.txt, times.txt + " + options.kitti_image_folder +
                        "/, images/ + K.txt)");
    }
  }
  if (!status) return status;
  if (Status s = finish(&d); !s) return s;
  return d;
}

Status loadFrame(const Dataset& dataset, std::size_t index, MutableImageView8 out) {
  if (index >= dataset.frames.size()) {
    return Status(Errc::kInvalid, dataset.root + ": frame " + std::to_string(index) + " out of range (" +
                                      std::to_string(dataset.frames.size()) + " frames)");
  }
  const std::string& path = dataset.frames[index].image_path;
  cv::Mat image;
  if (Status s = decodeGray(path, &image); !s) return s;
  if (Status s = checkImageSize(dataset.camera, image.cols, image.rows, path); !s) return s;
  if (out.empty() || out.width != image.cols || out.height != image.rows || out.stride < out.width) {
    return Status(Errc::kInvalid, path + ": destination is " + std::to_string(out.width) + "x" +
                                      std::to_string(out.height) + ", the image is " + std::to_string(image.cols) + "x" +
                                      std::to_string(image.rows));
  }
  for (int y = 0; y < image.rows; ++y) {
    std::memcpy(out.row(y), image.ptr<std::uint8_t>(y), static_cast<std::size_t>(image.cols));
  }
  return Status::ok();
}

Status loadFrame(const Dataset& dataset, std::size_t index, Image8* out) {
  out->resize(dataset.camera.width, dataset.camera.height);
  return loadFrame(dataset, index, out->view());
}

std::ptrdiff_t groundTruthIndex(const Dataset& dataset, std::size_t frame_index, std::int64_t max_dt_ns) {
  if (frame_index >= dataset.frames.size()) return -1;
  return io::nearestPoseIndex(dataset.groundtruth, dataset.frames[frame_index].t_ns, max_dt_ns);
}

}  // namespace flyvo::hal
