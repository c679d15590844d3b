#pragma once
// What the dataset layouts' readers share: file tests, image decoding, frame lists, the
// calibration and ground-truth loaders. Each layout's reader fills a Dataset; openDataset()
// picks the reader and finish()es the result.

#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "flyvo/camera/calibration.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/hal/replay/dataset.h"
#include "flyvo/io/trajectory_io.h"

namespace flyvo::hal {

namespace fs = std::filesystem;

bool isFile(const fs::path& p);
bool isDir(const fs::path& p);
// Decodes an image as 8-bit grey; kNotFound, kCorrupt with the file named.
Status decodeGray(const std::string& path, cv::Mat* out);
Status prefixed(const Status& s, const std::string& prefix);
// The T_BS of an ASL sensor.yaml: the sensor frame in the body (identity when absent).
Result<SE3> readSensorTbs(const std::string& path);
// Appends a frame; its time must be after the previous frame's (`line` of `path` is blamed).
Status appendFrame(Dataset* d, const std::string& path, int line, std::int64_t t_ns, std::string image_path);

// How a frame list's "<t> <file>" lines give the time.
enum class FrameListTime {
  kNs,           // integer nanoseconds only
  kSeconds,      // seconds, integer or decimal
  kNsOrSeconds,  // an integer is ns, a decimal seconds
};
struct FrameListFormat {
  FrameListTime time;
  const char* line;      // the expected line, for the error message
  const char* bad_time;  // what a bad timestamp is not, for the error message
};
// Reads "<t> <file>" (or "<t>,<file>") lines; relative files are taken from `base`.
Status readFrameList(const std::string& path, const fs::path& base, const FrameListFormat& format, Dataset* d);

// Takes the camera, mount and rate of a calibration read from `path`.
void useCalibration(const CameraCalibration& calib, const std::string& path, Dataset* d);
// flyvo's camera YAML, or an EuRoC/Kalibr sensor.yaml.
Status loadFlyvoCameraYaml(const std::string& path, Dataset* d);
// Reads ground truth in the format detected from the file; body poses become camera poses.
Status loadGroundTruth(const std::string& path, bool is_body, const SE3& T_imu_cam, Dataset* d,
                       const io::TrajectoryReadOptions& base_options = {});
bool groundTruthIsBody(const DatasetOptions& options, bool format_default_is_body);
// Size of the first image that exists.
Status firstImageSize(const Dataset& d, int* width, int* height, std::string* which);
// Drops frames after the last image that exists, keeping gaps inside.
void trimToExistingImages(Dataset* d, const std::string& list_name);
// Per-frame ground truth (KITTI, UZH): keeps the poses of the frames kept.
void trimGroundTruth(Dataset* d);

// The layouts' readers (the layout detection is openDataset()'s).
Status openEuroc(const fs::path& root, const DatasetOptions& options, Dataset* d);
Status openTum(const fs::path& root, const DatasetOptions& options, Dataset* d);
Status openKitti(const fs::path& root, const DatasetOptions& options, Dataset* d);
Status openUzhVamr(const fs::path& root, const DatasetOptions& options, Dataset* d);
Status openTumMono(const fs::path& root, const DatasetOptions& options, Dataset* d);
Status openImageList(const fs::path& list, const DatasetOptions& options, Dataset* d);

}  // namespace flyvo::hal
