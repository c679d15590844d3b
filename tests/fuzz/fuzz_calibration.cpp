// libFuzzer harness for the calibration files (src/camera/calibration). The first byte picks
// the reader (its value plus 2, modulo 5, so that the seeds' '0' to '4' pick them in this
// order): flyvo's camera YAML, an EuRoC sensor.yaml, a KITTI calib.txt, UZH VAMR's K.txt and
// D.txt (two parts separated by a "%%" line), a TUM monoVO camera.txt. An accepted calibration
// is validated and used once (project and unproject a point); a flyvo camera YAML that loads
// must save and load back to the same numbers.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flyvo/camera/calibration.h"
#include "fuzz_input.h"

namespace {

// KITTI and UZH files carry no image size: the size the replay reader passes for the seeds.
constexpr int kWidth = 32;
constexpr int kHeight = 24;

void use(const flyvo::CameraModel& camera) {
  if (!camera.validate()) return;
  (void)flyvo::checkImageSize(camera, kWidth, kHeight, "fuzz");
  Eigen::Vector2d uv;
  Eigen::Vector3d bearing;
  if (camera.project(Eigen::Vector3d(0.1, -0.2, 1.0), &uv)) (void)camera.unproject(uv, &bearing);
  (void)camera.unproject(Eigen::Vector2d(camera.cx, camera.cy), &bearing);
}

// Bit for bit, so that a NaN the file held compares equal to itself.
bool same(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

bool sameNumbers(const flyvo::CameraCalibration& a, const flyvo::CameraCalibration& b) {
  const flyvo::CameraModel& x = a.camera;
  const flyvo::CameraModel& y = b.camera;
  bool equal = x.width == y.width && x.height == y.height && x.distortion == y.distortion && same(x.fx, y.fx) &&
               same(x.fy, y.fy) && same(x.cx, y.cx) && same(x.cy, y.cy);
  for (std::size_t i = 0; i < x.d.size(); ++i) equal = equal && same(x.d[i], y.d[i]);
  const Eigen::Matrix4d ma = a.T_imu_cam.matrix();
  const Eigen::Matrix4d mb = b.T_imu_cam.matrix();
  for (int i = 0; i < 16; ++i) equal = equal && same(ma(i), mb(i));
  return equal && a.has_T_imu_cam == b.has_T_imu_cam && same(a.rate_hz, b.rate_hz);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::vector<std::string_view> parts = flyvo::fuzz::splitInput(data + 1, size - 1, 2);
  const flyvo::fuzz::fs::path dir = flyvo::fuzz::scratchDir();
  const std::string first = (dir / "calibration").string();
  const std::string second = (dir / "second").string();
  flyvo::fuzz::writePart(parts, 0, first);
  flyvo::fuzz::writePart(parts, 1, second);
  switch ((data[0] + 2) % 5) {
    case 0: {
      auto calib = flyvo::loadCameraYaml(first);
      if (!calib) break;
      use(calib->camera);
      const std::string saved = (dir / "saved.yaml").string();
      if (!flyvo::saveCameraYaml(saved, *calib)) break;
      auto again = flyvo::loadCameraYaml(saved);
      if (!again || !sameNumbers(*calib, *again)) std::abort();
      break;
    }
    case 1:
      if (auto calib = flyvo::loadEurocSensorYaml(first)) use(calib->camera);
      break;
    case 2:
      if (auto camera = flyvo::loadKittiCalib(first, "P0", kWidth, kHeight)) use(*camera);
      break;
    case 3:
      if (auto camera = flyvo::loadUzhCalib(first, second, kWidth, kHeight)) use(*camera);
      break;
    default:
      if (auto camera = flyvo::loadTumMonoCamera(first)) use(*camera);
      break;
  }
  return 0;
}
