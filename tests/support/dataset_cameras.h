#pragma once
// Cameras the tests share: a one-line builder, and the calibrations of the datasets whose
// files the tests read or whose lenses they model. Each dataset camera is written once here so
// that a test comparing what it loads and a test exercising the model use the same numbers.

#include <array>

#include "flyvo/camera/camera_model.h"

namespace flyvo::testsupport {

inline CameraModel makeCamera(int width, int height, double fx, double fy, double cx, double cy,
                              DistortionModel distortion = DistortionModel::kNone, std::array<double, 4> d = {}) {
  return CameraModel{
      .width = width, .height = height, .fx = fx, .fy = fy, .cx = cx, .cy = cy, .distortion = distortion, .d = d};
}

// UZH VAMR exercise 1, converted to normalised radtan (see its SOURCE.md): stronger than EuRoC.
inline CameraModel uzhVamrCam() {
  return makeCamera(752, 480, 420.506712, 420.610940, 355.208298, 250.336787, DistortionModel::kRadTan,
                    {-0.29668127, 0.08085691, 0.0, 0.0});
}

// A typical Kalibr equidistant calibration (TUM-VI cam0 style, 512x512, ~190 deg lens).
inline CameraModel tumviFisheyeCam() {
  return makeCamera(512, 512, 190.97847715128717, 190.9733070521226, 254.93170605935475, 256.8974428996504,
                    DistortionModel::kEquidistant,
                    {0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182});
}

// TUM monoVO sequence_01's camera.txt (FOV model, intrinsics relative to 1280x1024), in
// pixels: fx = 0.349153 * 1280, cx = 0.493140 * 1280 - 0.5, and so on.
inline CameraModel tumMonoFovCam() {
  return makeCamera(1280, 1024, 446.91584, 447.071232, 630.7192, 510.497504, DistortionModel::kFov,
                    {0.933271, 0.0, 0.0, 0.0});
}

// KITTI odometry sequence 07, P0 of calib.txt: rectified, no distortion.
inline CameraModel kittiP0Cam() { return makeCamera(1226, 370, 707.0912, 707.0912, 601.8873, 183.1104); }

}  // namespace flyvo::testsupport
