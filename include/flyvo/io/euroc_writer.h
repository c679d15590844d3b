#pragma once
// Writes an EuRoC/ASL dataset folder that the EuRoC reader (flyvo/hal/replay/dataset.h), Kalibr and
// the usual VO tools read back:
//   <root>/mav0/cam0/data.csv                 "#timestamp [ns],filename"
//   <root>/mav0/cam0/data/<t_ns>.png          8-bit grey, fixed PNG compression level
//   <root>/mav0/cam0/sensor.yaml              T_BS, rate_hz, resolution, pinhole intrinsics,
//                                             distortion model + coefficients
//   <root>/mav0/body.yaml
//   <root>/mav0/state_groundtruth_estimate0/{data.csv,sensor.yaml}   when ground truth is added
// The same input gives byte-identical files (no dates, fixed number formatting, fixed PNG
// settings). Used by the synthetic renderer and the capture tool: not a per-frame flight path,
// so it may allocate (PNG encoding does).

#include <cstdint>
#include <fstream>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo::io {

struct EurocWriterOptions {
  std::string root;               // created if missing; mav0/ goes inside
  CameraModel camera;             // its size must match every frame
  SE3 T_imu_cam;                  // camera in the body frame (EuRoC's T_BS of cam0)
  double rate_hz = 20.0;          // written to sensor.yaml
  int png_compression = 3;        // 0..9; fixed so the bytes do not depend on library defaults
  std::string comment = "flyvo";  // sensor.yaml comment line (no newlines)
};

// Encodes an 8-bit grey image as PNG at a fixed compression level (0..9) into *png, reusing its
// capacity. Thread-safe; the bytes depend only on the pixels and the level.
Status encodePng(ImageView8 image, int compression, std::vector<std::uint8_t>* png);

// One writer per folder, used from one thread at a time.
class EurocWriter {
 public:
  EurocWriter() = default;
  ~EurocWriter();  // calls close() if still open; a failure there is lost, so call close()
  EurocWriter(const EurocWriter&) = delete;
  EurocWriter& operator=(const EurocWriter&) = delete;

  // Creates the folders and writes sensor.yaml. Fails (naming the key or path) on a bad camera
  // model, rate or compression level, or when the folder cannot be written. Files already in
  // the folder with the same names are overwritten.
  Status open(const EurocWriterOptions& options);

  // One frame; t_ns must increase and the image must be the camera's size.
  Status addFrame(std::int64_t t_ns, ImageView8 image);
  // The same for a frame already encoded with encodePng() (e.g. on a worker thread, so a
  // multi-threaded producer does not serialise on PNG compression).
  Status addEncodedFrame(std::int64_t t_ns, std::span<const std::uint8_t> png);

  // Ground truth of the body frame (EuRoC convention) with velocity in the world frame; IMU
  // biases are written as zero. t_ns must increase.
  Status addGroundTruth(std::int64_t t_ns, const SE3& T_w_b, const Eigen::Vector3d& v_w = Eigen::Vector3d::Zero());
  // The same from a camera pose: T_w_b = T_w_c * T_imu_cam^-1.
  Status addCameraGroundTruth(std::int64_t t_ns, const SE3& T_w_c,
                              const Eigen::Vector3d& v_w = Eigen::Vector3d::Zero());

  // Flushes and closes every file. Safe to call twice.
  Status close();

  bool isOpen() const { return open_; }
  const std::string& cameraFolder() const { return cam_dir_; }  // <root>/mav0/cam0
  std::size_t frameCount() const { return frame_count_; }

 private:
  EurocWriterOptions options_;
  std::string cam_dir_;
  std::string gt_dir_;
  std::ofstream frames_csv_;
  std::ofstream gt_csv_;
  std::int64_t last_frame_t_ns_ = 0;
  std::int64_t last_gt_t_ns_ = 0;
  std::size_t frame_count_ = 0;
  std::size_t gt_count_ = 0;
  bool open_ = false;
  std::vector<std::uint8_t> png_;  // encoding buffer, reused across frames
};

}  // namespace flyvo::io
