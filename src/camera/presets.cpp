#include "flyvo/camera/presets.h"

namespace flyvo {

CameraModel eurocCam0() {
  CameraModel c;
  c.width = 752;
  c.height = 480;
  c.fx = 458.654;
  c.fy = 457.296;
  c.cx = 367.215;
  c.cy = 248.375;
  c.distortion = DistortionModel::kRadTan;
  c.d = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
  return c;
}

}  // namespace flyvo
