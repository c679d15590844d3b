#include "flyvo/vision/undistort.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "flyvo/vision/kernels.h"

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
    tap_xy_.clear();
    tap_fx_.clear();
    tap_fy_.clear();
    zero_runs_.clear();
    return Status::ok();
  }
  if (cam.width > 32767 || cam.height > 32767) {
    return {Errc::kUnsupported, "Undistorter: image " + std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                                    " exceeds the 16-bit taps (32767 pixels a side)"};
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
      const std::size_t i =
          static_cast<std::size_t>(v) * static_cast<std::size_t>(cam.width) + static_cast<std::size_t>(u);
      map_u_[i] = static_cast<float>(uv.x());
      map_v_[i] = static_cast<float>(uv.y());
      ++valid;
    }
  }
  // Fixed-point taps for apply(). A source exactly on the last column/row has fraction 0
  // there; it is moved one tap inwards with fraction 1 so the 2x2 read stays inside.
  tap_xy_.assign(2 * n, 0);
  tap_fx_.assign(n, 0);
  tap_fy_.assign(n, 0);
  zero_runs_.clear();
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const std::size_t i =
          static_cast<std::size_t>(v) * static_cast<std::size_t>(cam.width) + static_cast<std::size_t>(u);
      if (map_u_[i] < 0.0f) {
        if (!zero_runs_.empty() && zero_runs_.back().v == v && zero_runs_.back().u_end == u) {
          ++zero_runs_.back().u_end;
        } else {
          zero_runs_.push_back(ZeroRun{v, u, u + 1});
        }
        continue;
      }
      int x0 = static_cast<int>(map_u_[i]);
      int y0 = static_cast<int>(map_v_[i]);
      int fx = static_cast<int>(std::lround((map_u_[i] - static_cast<float>(x0)) * static_cast<float>(kRemapOne)));
      int fy = static_cast<int>(std::lround((map_v_[i] - static_cast<float>(y0)) * static_cast<float>(kRemapOne)));
      if (x0 >= cam.width - 1) {
        x0 = cam.width - 2;
        fx = kRemapOne;
      }
      if (y0 >= cam.height - 1) {
        y0 = cam.height - 2;
        fy = kRemapOne;
      }
      tap_xy_[2 * i] = static_cast<std::int16_t>(x0);
      tap_xy_[2 * i + 1] = static_cast<std::int16_t>(y0);
      tap_fx_[i] = static_cast<std::uint16_t>(fx);
      tap_fy_[i] = static_cast<std::uint16_t>(fy);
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
    const auto row = static_cast<std::size_t>(v) * static_cast<std::size_t>(w);
    remapBilinear10(in.data, in.stride, tap_xy_.data() + 2 * row, tap_fx_.data() + row, tap_fy_.data() + row, w,
                    out.row(v));
  }
  for (const ZeroRun& z : zero_runs_) std::fill(out.row(z.v) + z.u_begin, out.row(z.v) + z.u_end, std::uint8_t{0});
}

bool Undistorter::distortedPixel(const Eigen::Vector2f& px, Eigen::Vector2f* src) const {
  if (!active_) {
    *src = px;
    return true;
  }
  const int u = static_cast<int>(std::lround(px.x()));
  const int v = static_cast<int>(std::lround(px.y()));
  if (u < 0 || v < 0 || u >= distorted_.width || v >= distorted_.height) return false;
  const std::size_t i =
      static_cast<std::size_t>(v) * static_cast<std::size_t>(distorted_.width) + static_cast<std::size_t>(u);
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
