#pragma once
// Calibrations of real sensors that flyvo's synthetic data, tests and benchmarks reuse, so that
// each is typed once.

#include "flyvo/camera/camera_model.h"

namespace flyvo {

// EuRoC V1_01_easy cam0 (mav0/cam0/sensor.yaml, the VI-Sensor's left camera): 752x480 with the
// strong radial-tangential distortion the tracker has to handle.
CameraModel eurocCam0();

}  // namespace flyvo
