#pragma once
// A test fixture renderer: a textured ground plane (world z = 0) seen by a pinhole or a
// distorted camera, with exact depth. The texture is value noise over several scales plus
// sharp-edged "rocks" (discs), so it has both smooth gradients and FAST corners. Deterministic
// and header-only; used by tests/vision, tests/frontend and bench/tracker.
//
// It stays beside hal/synth rather than on it: these tests need an exact plane whose depth
// has a closed form (rayToGround), so that alignment and tracking errors are measured against
// the analytic answer, and their thresholds are set on this texture. hal/synth's terrain is a
// relief with craters and rocks whose depth comes from ray marching, its texture is another.
// ground_truth_depth.h gives the tracker this plane's exact depth.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "value_noise.h"

namespace flyvo::testing {

inline std::uint32_t hash3(std::int32_t x, std::int32_t y, std::uint32_t salt) {
  std::uint32_t h =
      static_cast<std::uint32_t>(x) * 0x8da6b343u ^ static_cast<std::uint32_t>(y) * 0xd8163841u ^ salt * 0xcb1ab31fu;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}
inline double hashUnit(std::int32_t x, std::int32_t y, std::uint32_t salt) {
  return static_cast<double>(hash3(x, y, salt) & 0xffffffu) / static_cast<double>(0x1000000);
}

inline double valueNoise(double x, double y, std::uint32_t salt) {
  return testsupport::smoothValueNoise<std::int32_t>(
      x, y, [salt](std::int32_t ix, std::int32_t iy) { return hashUnit(ix, iy, salt); });
}

// Grey level (0..255, not clamped) of the ground at world (x, y) metres.
inline double groundTexture(double x, double y) {
  double g = 128.0;
  g += 70.0 * (valueNoise(x / 0.9, y / 0.9, 1) - 0.5);
  g += 50.0 * (valueNoise(x / 0.25, y / 0.25, 2) - 0.5);
  g += 30.0 * (valueNoise(x / 0.07, y / 0.07, 3) - 0.5);
  // Rocks: at most one disc per 0.15 m cell, looked up in the 3x3 neighbourhood.
  constexpr double kCell = 0.15;
  const auto cx = static_cast<std::int32_t>(std::floor(x / kCell));
  const auto cy = static_cast<std::int32_t>(std::floor(y / kCell));
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const std::int32_t ix = cx + dx, iy = cy + dy;
      if (hashUnit(ix, iy, 10) > 0.6) continue;
      const double rx = (ix + hashUnit(ix, iy, 11)) * kCell;
      const double ry = (iy + hashUnit(ix, iy, 12)) * kCell;
      const double r = 0.02 + 0.05 * hashUnit(ix, iy, 13);
      const double dist2 = (x - rx) * (x - rx) + (y - ry) * (y - ry);
      if (dist2 < r * r) g += (hashUnit(ix, iy, 14) > 0.5 ? 1.0 : -1.0) * (40.0 + 40.0 * hashUnit(ix, iy, 15));
    }
  }
  return g;
}

// Ground point hit by the ray through pixel (u, v); returns the depth along the camera z
// axis, or a negative value when the ray misses the ground.
inline double rayToGround(const CameraModel& cam, const SE3& T_w_c, double u, double v, Eigen::Vector3d* p_w) {
  const Eigen::Vector3d d_c((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
  const Eigen::Vector3d d_w = T_w_c.unitQuaternion() * d_c;
  const Eigen::Vector3d& o = T_w_c.translation();
  if (std::abs(d_w.z()) < 1e-12) return -1.0;
  const double lambda = -o.z() / d_w.z();
  if (p_w) *p_w = o + lambda * d_w;
  return lambda;
}

// Ground point and z-depth through pixel (u, v) of a camera with distortion (the pixel's
// bearing from cam.unproject); negative when the pixel has no bearing or misses the ground.
inline double rayToGroundDistorted(const CameraModel& cam, const SE3& T_w_c, double u, double v, Eigen::Vector3d* p_w) {
  Eigen::Vector3d b;
  if (!cam.unproject(Eigen::Vector2d(u, v), &b) || !(b.z() > 1e-9)) return -1.0;
  const Eigen::Vector3d d_w = T_w_c.unitQuaternion() * (b / b.z());
  const Eigen::Vector3d& o = T_w_c.translation();
  if (std::abs(d_w.z()) < 1e-12) return -1.0;
  const double lambda = -o.z() / d_w.z();
  if (p_w) *p_w = o + lambda * d_w;
  return lambda;
}

// Renders the ground through `ray` (rayToGround or rayToGroundDistorted) with 2x2
// supersampling into img (resized to the camera size).
template <class Ray>
inline void renderGroundThrough(const CameraModel& cam, const SE3& T_w_c, Ray ray, Image8* img) {
  img->resize(cam.width, cam.height);
  for (int v = 0; v < cam.height; ++v) {
    std::uint8_t* row = img->data() + static_cast<std::ptrdiff_t>(v) * cam.width;
    for (int u = 0; u < cam.width; ++u) {
      double sum = 0.0;
      for (int s = 0; s < 4; ++s) {
        Eigen::Vector3d p_w;
        const double su = u - 0.25 + 0.5 * (s & 1), sv = v - 0.25 + 0.5 * (s >> 1);
        sum += ray(cam, T_w_c, su, sv, &p_w) > 0.0 ? groundTexture(p_w.x(), p_w.y()) : 0.0;
      }
      row[u] = static_cast<std::uint8_t>(std::clamp(std::lround(0.25 * sum), 0L, 255L));
    }
  }
}

// The ground through a pinhole camera (its distortion ignored).
inline void renderGround(const CameraModel& cam, const SE3& T_w_c, Image8* img) {
  renderGroundThrough(cam, T_w_c, rayToGround, img);
}

// The ground through a camera with distortion.
inline void renderGroundDistorted(const CameraModel& cam, const SE3& T_w_c, Image8* img) {
  renderGroundThrough(cam, T_w_c, rayToGroundDistorted, img);
}

inline CameraModel testCamera(int width = 752, int height = 480) {
  CameraModel cam;
  cam.width = width;
  cam.height = height;
  cam.fx = 0.61 * width;
  cam.fy = 0.61 * width;
  cam.cx = 0.5 * width - 0.3;
  cam.cy = 0.5 * height + 0.2;
  return cam;
}

// A camera at height h above the ground looking straight down (camera x = world x,
// camera z = world -z), then rotated by small roll/pitch/yaw (radians).
inline SE3 downwardPose(const Eigen::Vector3d& position, double roll = 0.0, double pitch = 0.0, double yaw = 0.0) {
  Eigen::Matrix3d R_w_down;
  R_w_down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_w_down *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return SE3(R, position);
}

}  // namespace flyvo::testing
