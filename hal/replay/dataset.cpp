#include "flyvo/hal/replay/dataset.h"

#include <algorithm>
#include <cstring>
#include <iterator>

#include <opencv2/core.hpp>

#include "dataset_reader.h"
#include "flyvo/camera/calibration.h"
#include "flyvo/io/trajectory_io.h"

namespace flyvo::hal {

const char* datasetFormatName(DatasetFormat format) {
  // By DatasetFormat.
  constexpr const char* kNames[] = {"EuRoC/ASL", "TUM RGB-D", "TUM monoVO", "KITTI odometry", "image list", "UZH VAMR"};
  const auto i = static_cast<std::size_t>(format);
  return i < std::size(kNames) ? kNames[i] : "unknown";
}

namespace {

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
      return Status(Errc::kUnsupported, path + ": not a dataset flyvo knows (looked for mav0/" + options.euroc_camera +
                                            "/data.csv, rgb.txt, times.txt + camera.txt, times.txt + " +
                                            options.kitti_image_folder + "/, images/ + K.txt)");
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
                                      std::to_string(out.height) + ", the image is " + std::to_string(image.cols) +
                                      "x" + std::to_string(image.rows));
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
