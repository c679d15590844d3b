#include "dataset_reader.h"

#include <exception>

#include <opencv2/imgcodecs.hpp>

#include "flyvo/camera/calibration.h"
#include "flyvo/core/file.h"
#include "flyvo/io/text_parse.h"

namespace flyvo::hal {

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
  if (Status s = checkInputFile(path, "image file"); !s) return s;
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
  } catch (const std::exception& e) {  // OpenCV's parser lets std::length_error out (an empty key)
    return Status(Errc::kCorrupt, path + ": not valid YAML (" + e.what() + ")");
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

Status readFrameList(const std::string& path, const fs::path& base, const FrameListFormat& format, Dataset* d) {
  Result<io::TextFile> file = io::readTextFile(path);
  if (!file) return file.status();
  if (file->data.empty()) return Status(Errc::kInvalid, path + ": empty frame list (no frames)");
  std::vector<std::string_view> fields;
  for (const io::TextLine& line : file->data) {
    io::splitFields(line.text, &fields);
    if (fields.size() < 2 || fields[1].empty()) {
      return Status(Errc::kCorrupt, io::where(path, line.number) + ": expected " + format.line + ", found " +
                                        std::to_string(fields.size()) + " field(s)");
    }
    std::int64_t t_ns = 0;
    const bool is_integer = fields[0].find_first_of(".eE") == std::string_view::npos;
    const bool as_ns = format.time == FrameListTime::kNs || (format.time == FrameListTime::kNsOrSeconds && is_integer);
    const bool ok = as_ns ? io::parseInt64(fields[0], &t_ns) : io::parseSecondsToNs(fields[0], &t_ns);
    if (!ok) {
      return Status(Errc::kCorrupt,
                    io::where(path, line.number) + ": timestamp '" + std::string(fields[0]) + "' " + format.bad_time);
    }
    const fs::path image{std::string(fields[1])};
    const std::string image_path = image.is_absolute() ? image.string() : (base / image).string();
    if (Status s = appendFrame(d, path, line.number, t_ns, image_path); !s) return s;
  }
  return Status::ok();
}

void useCalibration(const CameraCalibration& calib, const std::string& path, Dataset* d) {
  d->camera = calib.camera;
  if (calib.has_T_imu_cam) d->T_imu_cam = calib.T_imu_cam;
  if (calib.rate_hz > 0.0) d->rate_hz = calib.rate_hz;
  d->calibration_path = path;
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
  useCalibration(*calib, path, d);
  return Status::ok();
}

// Reads ground truth with the format detected from the file, converting body poses.
Status loadGroundTruth(const std::string& path, bool is_body, const SE3& T_imu_cam, Dataset* d,
                       const io::TrajectoryReadOptions& base_options) {
  io::TrajectoryReadOptions options = base_options;
  if (is_body) options.T_imu_cam = T_imu_cam;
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

}  // namespace flyvo::hal
