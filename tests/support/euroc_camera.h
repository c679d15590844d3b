#pragma once
// The default camera of the tests and benchmarks: EuRoC V1_01_easy cam0
// (mav0/cam0/sensor.yaml), 752x480 with the strong radtan the tracker has to handle. Tests that
// read that sensor.yaml compare what they load with it (expect_camera.h).

#include "flyvo/camera/camera_model.h"

namespace flyvo::testsupport {

inline CameraModel eurocCam0() {
  return CameraModel{.width = 752,
                     .height = 480,
                     .fx = 458.654,
                     .fy = 457.296,
                     .cx = 367.215,
                     .cy = 248.375,
                     .distortion = DistortionModel::kRadTan,
                     .d = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}};
}

}  // namespace flyvo::testsupport
