#include "flyvo/vision/undistort.h"

#include <cmath>

namespace flyvo::vision {

namespace {
constexpr int kTapOne = 1024;  // fixed-point 1.0 of the undistortion weights (10 bits)
}  // namespace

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
    taps_.clear();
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
  // Fixed-point taps for apply(). A source exactly on the last column/row has fraction 0
  // there; it is moved one tap inwards with fraction 1 so the 2x2 read stays inside.
  taps_.assign(n, Tap{});
  for (std::size_t i = 0; i < n; ++i) {
    if (map_u_[i] < 0.0f) continue;
    int x0 = static_cast<int>(map_u_[i]);
    int y0 = static_cast<int>(map_v_[i]);
    int fx = static_cast<int>(std::lround((map_u_[i] - static_cast<float>(x0)) * static_cast<float>(kTapOne)));
    int fy = static_cast<int>(std::lround((map_v_[i] - static_cast<float>(y0)) * static_cast<float>(kTapOne)));
    if (x0 >= cam.width - 1) {
      x0 = cam.width - 2;
      fx = kTapOne;
    }
    if (y0 >= cam.height - 1) {
      y0 = cam.height - 2;
      fy = kTapOne;
    }
    taps_[i] = Tap{static_cast<std::int16_t>(x0), static_cast<std::int16_t>(y0), static_cast<std::uint16_t>(fx),
                   static_cast<std::uint16_t>(fy)};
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
  const std::ptrdiff_t s = in.stride;
  for (int v = 0; v < h; ++v) {
    std::uint8_t* dst = out.row(v);
    const Tap* tap = taps_.data() + static_cast<std::ptrdiff_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      const Tap t = tap[u];
      if (t.x0 < 0) {
        dst[u] = 0;
        continue;
      }
      // Integer bilinear with 10-bit weights (as OpenCV's remap does with 5): within 0.25
      // grey levels of the float interpolation before rounding, and no float conversions.
      const std::uint8_t* p = in.data + t.y0 * s + t.x0;
      const int fx = t.fx, fy = t.fy;
      const int top = p[0] * (kTapOne - fx) + p[1] * fx;
      const int bot = p[s] * (kTapOne - fx) + p[s + 1] * fx;
      dst[u] = static_cast<std::uint8_t>((top * (kTapOne - fy) + bot * fy + (1 << 19)) >> 20);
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
