#pragma once
// Calibration loaders: EuRoC/Kalibr sensor.yaml, KITTI calib.txt, UZH VAMR K.txt + D.txt, TUM
// monoVO / DSO camera.txt, and flyvo's own camera YAML (read and write). They run once at
// start-up, so they may allocate; none throws. Every error names the file and the key or line at fault.
//
// The YAML readers use cv::FileStorage, which treats a file without a leading `%YAML`
// directive as XML; such files (Kalibr writes none) are read with `%YAML:1.0` put in front.

#include <string>
#include <string_view>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/status.h"
#include "flyvo/geometry/se3.h"

namespace flyvo {

struct CameraCalibration {
  CameraModel camera;
  // Camera frame to the dataset's body (IMU or rig) frame: p_imu = T_imu_cam * p_cam; the file
  // key T_B_C (Kalibr's T_BS). Identity when the file has none.
  SE3 T_imu_cam;
  bool has_T_imu_cam = false;
  double rate_hz = 0.0;  // nominal frame rate; 0 when the file gives none
};

// Kalibr / EuRoC / ROS names: "none", "radtan", "radial-tangential", "plumb_bob",
// "equidistant", "equi", "fov" (one coefficient, omega). kUnsupported for anything else, naming it.
Result<DistortionModel> parseDistortionModel(std::string_view name);

// EuRoC `mav0/camN/sensor.yaml` (Kalibr's sensor definition, starting with `%YAML:1.0`):
// T_BS {rows, cols, data}, rate_hz, resolution, camera_model (pinhole only),
// intrinsics [fu fv cu cv], distortion_model, distortion_coefficients.
Result<CameraCalibration> loadEurocSensorYaml(const std::string& path);

// KITTI `calib.txt`: the line `<name>: ` followed by a row-major 3x4 projection matrix of a
// rectified camera (so no distortion). KITTI gives no image size: the caller passes it.
Result<CameraModel> loadKittiCalib(const std::string& path, std::string_view name, int width, int height);

// UZH "Vision Algorithms for Mobile Robotics" K.txt (3x3) + D.txt (k1 k2 of the radial model
// applied to pixel offsets from the principal point). Converted to normalised radtan with
// k1_n = k1 fx fy and k2_n = k2 (fx fy)^2, which is exact for fx == fy and about 0.03 px off
// for the course camera (fx, fy differ by 0.025%). The image size is passed by the caller.
Result<CameraModel> loadUzhCalib(const std::string& k_path, const std::string& d_path, int width, int height);

// TUM monoVO / DSO `camera.txt`: line 1 the model, either five bare numbers `fx fy cx cy omega`
// (FOV, as TUM monoVO ships) or a name and its numbers (`FOV fx fy cx cy omega`, `Pinhole fx fy
// cx cy 0`, `RadTan|OpenCV fx fy cx cy k1 k2 p1 p2`, `EquiDistant|KannalaBrandt fx fy cx cy k1 k2
// k3 k4`); line 2 `<width> <height>`. Intrinsics with cx, cy < 1 are relative to the image size
// (DSO's convention, pixel corner at 0). Lines 3-4, DSO's rectification target, are ignored:
// flyvo resamples with its own undistorter or tracks on the raw image (resample_to_pinhole).
Result<CameraModel> loadTumMonoCamera(const std::string& path);

// flyvo's camera YAML: width, height, camera_model (pinhole), distortion_model, intrinsics
// [fx fy cx cy], distortion_coefficients (omitted for none), optional rate_hz, optional
// T_B_C {rows: 4, cols: 4, data: [16 row-major]}. Doubles are written with 17 significant
// digits, so save then load gives back the same numbers.
Result<CameraCalibration> loadCameraYaml(const std::string& path);
Status saveCameraYaml(const std::string& path, const CameraCalibration& calibration);

// Fails (kInvalid) unless the image is the size the calibration was made for. `where` names
// the image source in the message (e.g. the image file or "camera /dev/video0").
Status checkImageSize(const CameraModel& camera, int width, int height, std::string_view where);

}  // namespace flyvo
