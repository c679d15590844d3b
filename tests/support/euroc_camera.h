#pragma once
// The default camera of the tests and benchmarks: EuRoC V1_01_easy cam0
// (mav0/cam0/sensor.yaml), 752x480 with the strong radtan the tracker has to handle; the
// library's own preset (flyvo/camera/presets.h), which the renderer uses too. Tests that read
// that sensor.yaml compare what they load with it (expect_camera.h).

#include "flyvo/camera/camera_model.h"
#include "flyvo/camera/presets.h"

namespace flyvo::testsupport {

inline CameraModel eurocCam0() { return flyvo::eurocCam0(); }

}  // namespace flyvo::testsupport
