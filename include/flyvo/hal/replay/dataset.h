#pragma once
// Recorded datasets: one reader for the folder layouts flyvo replays, giving the frame list,
// the calibration and the ground truth as camera poses T_w_c. Opening runs once at start-up
// and may allocate; loadFrame() decodes one image (file decoding allocates inside OpenCV, which
// is acceptable for replay: it is not the flight path).
//
// Layouts (detected by openDataset):
//   kEuroc     <root>/mav0/cam0/{data.csv, data/*.png, sensor.yaml}; ground truth from
//              options.groundtruth_path, mav0/state_groundtruth_estimate0/data.csv,
//              mav0/vicon0/data.csv, or <root>/groundtruth/*.csv, in that order. EuRoC ground
//              truth is the body (IMU) pose: T_w_c = T_w_b * T_imu_cam with T_imu_cam = cam0's T_BS.
//   kTum       <root>/rgb.txt ("t_s path"), groundtruth.txt (TUM, camera poses), and a flyvo
//              camera YAML (TUM has no standard one): <root>/camera.yaml or options.
//   kTumMono   <root>/{times.txt ("id t_s [exposure_ms]"), images/<id>.jpg|png, camera.txt (DSO
//              format: FOV, Pinhole, RadTan, EquiDistant)}, ground truth from
//              groundtruthSync.txt or groundtruth.txt (TUM, camera poses; the release covers
//              only the start and end of each sequence). Photometric calibration is not used.
//   kKitti     <root>/{image_0/%06d.png, times.txt, calib.txt (P0)}, poses from
//              options.groundtruth_path, <root>/poses/*.txt (if one) or
//              <root>/../../poses/<root name>.txt. Frames past the last image are dropped.
//   kImageList a text file of "<t> <image path>" lines (t: integer = ns, decimal = seconds;
//              relative paths from the list's folder) and a flyvo camera YAML beside it
//              (camera.yaml) or in options.
//   kUzhVamr   <root>/{images/img_%04d.jpg, K.txt, D.txt, poses.txt}; no timestamps: image i
//              is at (i-1)/uzh_rate_hz. The JPEGs are colour and are converted to grey.
// Ground truth with one pose per listed frame (KITTI, UZH) is cut to the frames kept; a
// ground-truth stream of its own (EuRoC, TUM, an explicit file) is kept whole, so associate
// by time (groundTruthIndex). `warnings` says when it does not cover every frame.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/geometry/trajectory.h"

namespace flyvo::hal {

enum class DatasetFormat { kEuroc, kTum, kTumMono, kKitti, kImageList, kUzhVamr };

const char* datasetFormatName(DatasetFormat format);

// Which frame the ground-truth file describes.
enum class GroundTruthFrame {
  kFormatDefault,  // body for EuRoC, camera for every other layout
  kCamera,
  kBody,  // converted with T_w_c = T_w_b * T_imu_cam
};

struct DatasetOptions {
  std::string groundtruth_path;  // overrides the ground truth found in the dataset
  GroundTruthFrame groundtruth_frame = GroundTruthFrame::kFormatDefault;
  std::string camera_yaml_path;  // flyvo camera YAML; overrides the dataset's calibration
  std::string euroc_camera = "cam0";
  std::string kitti_image_folder = "image_0";  // calib.txt line P<digit> follows the folder
  double uzh_rate_hz = 30.0;
};

struct DatasetFrame {
  std::int64_t t_ns = 0;
  std::string image_path;
};

struct Dataset {
  DatasetFormat format = DatasetFormat::kEuroc;
  std::string root;
  std::string calibration_path;  // where `camera` came from, for messages
  CameraModel camera;
  SE3 T_imu_cam;                     // camera to body; identity when the dataset has no body
  double rate_hz = 0.0;              // nominal frame rate (calibration, else median frame spacing)
  std::vector<DatasetFrame> frames;  // strictly increasing t_ns
  Trajectory groundtruth;            // camera poses T_w_c; empty when the dataset has none
  std::string groundtruth_path;
  std::vector<std::string> warnings;  // things that were accepted but worth saying
};

// Detects the layout of `path` (a folder, or a file for an image list) and reads it. Errors
// name the file (and line or key) at fault: a missing folder, no recognisable layout,
// non-monotonic timestamps, a calibration whose size does not match the first image, an empty
// or unreadable ground-truth file. Image files that are missing later in the sequence are not
// an error here (they are listed in `warnings`); loadFrame() and the replay camera report them.
Result<Dataset> openDataset(const std::string& path, const DatasetOptions& options = {});

// Decodes frame `index` as 8-bit grey. The first overload resizes *out (no allocation once
// its capacity is the camera size); the second writes into a view that must have the camera
// size. kNotFound for a missing file, kCorrupt for one that does not decode, kInvalid for a
// size that does not match the calibration; the message names the file.
Status loadFrame(const Dataset& dataset, std::size_t index, Image8* out);
Status loadFrame(const Dataset& dataset, std::size_t index, MutableImageView8 out);

// Index of the ground-truth pose for a frame (nearest in time within max_dt_ns), or -1.
std::ptrdiff_t groundTruthIndex(const Dataset& dataset, std::size_t frame_index, std::int64_t max_dt_ns = 1'000'000);

}  // namespace flyvo::hal
