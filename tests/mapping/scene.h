#pragma once
// Test fixture for the mapping and initialiser tests: a ground plane (world z = 0) with a
// multi-scale value-noise texture, optionally with boxes standing on it, rendered by ray
// casting through a CameraModel (so distorted cameras render correctly), with exact depth.
// Deterministic and header-only.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "value_noise.h"

namespace flyvo::mappingtest {

inline double lattice(std::int64_t x, std::int64_t y, std::uint64_t salt) {
  std::uint64_t h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull ^
                    (static_cast<std::uint64_t>(y) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full ^ salt;
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 29;
  return static_cast<double>(h >> 40) / static_cast<double>(1ull << 24);
}

inline double noise(double x, double y, std::uint64_t salt) {
  return testsupport::smoothValueNoise<std::int64_t>(
      x, y, [salt](std::int64_t ix, std::int64_t iy) { return lattice(ix, iy, salt); });
}

// Grey level of a surface point given 2-D surface coordinates (m).
inline double texture(double u, double v, std::uint64_t salt) {
  double g = 128.0;
  g += 90.0 * (noise(u / 0.35, v / 0.35, salt + 1) - 0.5);
  g += 70.0 * (noise(u / 0.09, v / 0.09, salt + 2) - 0.5);
  g += 50.0 * (noise(u / 0.03, v / 0.03, salt + 3) - 0.5);
  return g;
}

// Axis-aligned box on the ground: [x0,x1] x [y0,y1] x [0,h].
struct Box {
  double x0, x1, y0, y1, h;
};

struct Scene {
  std::vector<Box> boxes;
  std::uint64_t salt = 0;

  // Ray (origin o, direction d, world) to the first surface hit: distance s and grey level.
  bool cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* s_hit, double* grey) const {
    double best = 1e30;
    double g = 0.0;
    if (d.z() < -1e-12) {
      const double s = -o.z() / d.z();
      if (s > 0.0) {
        best = s;
        const Eigen::Vector3d X = o + s * d;
        g = texture(X.x(), X.y(), salt);
      }
    }
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      const Box& b = boxes[k];
      // Slab intersection.
      double tmin = 0.0, tmax = 1e30;
      int axis_hit = -1;
      const double lo[3] = {b.x0, b.y0, 0.0}, hi[3] = {b.x1, b.y1, b.h};
      bool miss = false;
      for (int a = 0; a < 3; ++a) {
        if (std::abs(d[a]) < 1e-15) {
          if (o[a] < lo[a] || o[a] > hi[a]) miss = true;
          continue;
        }
        double t0 = (lo[a] - o[a]) / d[a], t1 = (hi[a] - o[a]) / d[a];
        if (t0 > t1) std::swap(t0, t1);
        if (t0 > tmin) {
          tmin = t0;
          axis_hit = a;
        }
        tmax = std::min(tmax, t1);
      }
      if (miss || tmin > tmax || tmin <= 0.0 || tmin >= best) continue;
      best = tmin;
      const Eigen::Vector3d X = o + tmin * d;
      const std::uint64_t s = salt + 100 * (k + 1);
      g = axis_hit == 2   ? texture(X.x(), X.y(), s)
          : axis_hit == 0 ? texture(X.y(), X.z(), s + 7)
                          : texture(X.x(), X.z(), s + 13);
    }
    if (best >= 1e29) return false;
    *s_hit = best;
    *grey = g;
    return true;
  }

  // Renders with 2x2 supersampling. depth (optional) receives the distance along each
  // pixel-centre bearing (m), 0 where nothing is hit.
  void render(const CameraModel& cam, const SE3& T_w_c, Image8* img, std::vector<double>* depth = nullptr) const {
    img->resize(cam.width, cam.height);
    if (depth != nullptr) depth->assign(static_cast<std::size_t>(cam.width * cam.height), 0.0);
    const Eigen::Matrix3d R = T_w_c.rotationMatrix();
    const Eigen::Vector3d o = T_w_c.translation();
    for (int y = 0; y < cam.height; ++y) {
      for (int x = 0; x < cam.width; ++x) {
        double acc = 0.0;
        int n = 0;
        for (int sy = 0; sy < 2; ++sy) {
          for (int sx = 0; sx < 2; ++sx) {
            Eigen::Vector3d f;
            if (!cam.unproject(Eigen::Vector2d(x - 0.25 + 0.5 * sx, y - 0.25 + 0.5 * sy), &f)) continue;
            double s = 0.0, g = 0.0;
            if (cast(o, R * f.normalized(), &s, &g)) {
              acc += g;
              ++n;
            }
          }
        }
        const double v = n > 0 ? acc / n : 0.0;
        img->data()[y * cam.width + x] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
        if (depth != nullptr) {
          Eigen::Vector3d f;
          double s = 0.0, g = 0.0;
          if (cam.unproject(Eigen::Vector2d(x, y), &f) && cast(o, R * f.normalized(), &s, &g)) {
            (*depth)[static_cast<std::size_t>(y * cam.width + x)] = s;
          }
        }
      }
    }
  }

  // Distance along the unit bearing f_c (camera frame) to the first surface, or 0.
  double depthAlong(const SE3& T_w_c, const Eigen::Vector3d& f_c) const {
    double s = 0.0, g = 0.0;
    return cast(T_w_c.translation(), T_w_c.rotationMatrix() * f_c.normalized(), &s, &g) ? s : 0.0;
  }
};

// A camera looking straight down from height h at (x, y): camera z = world -z.
inline SE3 downwardPose(double x, double y, double h) {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  return SE3(R, Eigen::Vector3d(x, y, h));
}

inline CameraModel pinholeCamera(int w = 640, int h = 480, double f = 420.0) {
  CameraModel c;
  c.width = w;
  c.height = h;
  c.fx = f;
  c.fy = f;
  c.cx = 0.5 * (w - 1);
  c.cy = 0.5 * (h - 1);
  return c;
}

}  // namespace flyvo::mappingtest
