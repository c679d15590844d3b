#include "flyvo/vision/undistort.h"

#include <cmath>

namespace flyvo::vision {

Status Undistorter::configure(const CameraModel& cam) {
  if (Status s = cam.validate(); !s) return s;
  distorted_ = cam;
  pinhole_ = cam;
  pinhole_.distortion = DistortionModel::kNone;
  pinhole_.d = {};
  active_ = cam.distortion != DistortionModel::kNone;
  if (!active_) {
    map_u_.clear();
    map_v_.clear();
    return Status::ok();
  }
  const auto n = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
  map_u_.assign(n, -1.0f);
  map_v_.assign(n, -1.0f);
  std::size_t valid = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d p((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      Eigen::Vector2d uv;
      // Bilinear lookup needs the 2x2 neighbourhood inside the image.
      if (!cam.project(p, &uv) || !(uv.x() >= 0.0) || !(uv.y() >= 0.0) || uv.x() > cam.width - 1.0 ||
          uv.y() > cam.height - 1.0) {
        continue;
      }
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(cam.width) + static_cast<std::size_t>(u);
      map_u_[i] = static_cast<float>(uv.x());
      map_v_[i] = static_cast<float>(uv.y());
      ++valid;
    }
  }
  if (valid < n / 2) {
    return {Errc::kUnsupported, std::string("Undistorter: the ") + distortionModelName(cam.distortion) +
                                    " camera covers less than half of the pinhole image of the same intrinsics"};
  }
  return Status::ok();
}

void Undistorter::apply(const ImageView8& in, const MutableImageView8& out) const {
  const int w = distorted_.width;
  const int h = distorted_.height;
  for (int v = 0; v < h; ++v) {
    std::uint8_t* dst = out.row(v);
    const float* mu = map_u_.data() + static_cast<std::ptrdiff_t>(v) * w;
    const float* mv = map_v_.data() + static_cast<std::ptrdiff_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      const float su = mu[u];
      const float sv = mv[u];
      if (su < 0.0f) {
        dst[u] = 0;
        continue;
      }
      // The last row/column sit exactly on the border: clamp the second tap.
      const int x0 = static_cast<int>(su);
      const int y0 = static_cast<int>(sv);
      const int x1 = x0 + 1 < w ? x0 + 1 : x0;
      const std::ptrdiff_t dy = y0 + 1 < h ? in.stride : 0;
      const float ax = su - static_cast<float>(x0);
      const float ay = sv - static_cast<float>(y0);
      const std::uint8_t* r0 = in.row(y0);
      const float top = static_cast<float>(r0[x0]) + ax * static_cast<float>(r0[x1] - r0[x0]);
      const float bot = static_cast<float>(r0[x0 + dy]) + ax * static_cast<float>(r0[x1 + dy] - r0[x0 + dy]);
      dst[u] = static_cast<std::uint8_t>(top + ay * (bot - top) + 0.5f);
    }
  }
}

bool Undistorter::distortedPixel(const Eigen::Vector2f& px, Eigen::Vector2f* src) const {
  if (!active_) {
    *src = px;
    return true;
  }
  const int u = static_cast<int>(std::lround(px.x()));
  const int v = static_cast<int>(std::lround(px.y()));
  if (u < 0 || v < 0 || u >= distorted_.width || v >= distorted_.height) return false;
  const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(distorted_.width) + static_cast<std::size_t>(u);
  if (map_u_[i] < 0.0f) return false;
  *src = Eigen::Vector2f(map_u_[i], map_v_[i]);
  return true;
}

bool Undistorter::pinholePixel(const Eigen::Vector2f& src, Eigen::Vector2f* px) const {
  if (!active_) {
    *px = src;
    return true;
  }
  Eigen::Vector3d b;
  if (!distorted_.unproject(src.cast<double>(), &b) || !(b.z() > 1e-9)) return false;
  *px = Eigen::Vector2f(static_cast<float>(pinhole_.fx * b.x() / b.z() + pinhole_.cx),
                        static_cast<float>(pinhole_.fy * b.y() / b.z() + pinhole_.cy));
  return true;
}

}  // namespace flyvo::vision
