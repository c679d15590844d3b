#pragma once
// The terrain fixture of the tests and benchmarks: flyvo::synth's terrain seen through any
// CameraModel, with exact depth. Two grounds, each generated once per process and seed:
//   flat    TerrainConfig::flat, the plane z = 0 painted with the terrain's shaded texture
//           (soil, craters, rocks): its depth has a closed form (rayToGround), so alignment
//           and tracking are measured against the exact answer.
//   relief  the terrain itself (relief, craters, rocks): depth varies over every image, as a
//           general scene needs; its depth is the renderer's ray cast (depthAlong).
// A finer texel than the flights' (5 mm) suits the tests' low cameras; the 10 m tile repeats.
// Link flyvo::synth.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "flyvo/camera/camera_model.h"
#include "flyvo/core/image.h"
#include "flyvo/geometry/se3.h"
#include "flyvo/synth/synth.h"

namespace flyvo::testsupport {

enum class Ground { kFlat, kRelief };

// The flat ground's depth along the camera z axis through the camera-frame direction d_c
// (any length), and the point hit; negative when the ray misses the ground.
inline double planeDepth(const SE3& T_w_c, const Eigen::Vector3d& d_c, Eigen::Vector3d* p_w) {
  if (!(d_c.z() > 1e-9)) return -1.0;
  const Eigen::Vector3d d_w = T_w_c.unitQuaternion() * (d_c / d_c.z());
  const Eigen::Vector3d& o = T_w_c.translation();
  if (std::abs(d_w.z()) < 1e-12) return -1.0;
  const double lambda = -o.z() / d_w.z();
  if (p_w) *p_w = o + lambda * d_w;
  return lambda;
}

// The flat ground's z-depth through pixel (u, v) of a pinhole camera (cam's lens ignored).
inline double rayToGround(const CameraModel& cam, const SE3& T_w_c, double u, double v, Eigen::Vector3d* p_w) {
  return planeDepth(T_w_c, Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0), p_w);
}

// The same through cam's lens (the pixel's bearing from cam.unproject).
inline double rayToGroundDistorted(const CameraModel& cam, const SE3& T_w_c, double u, double v, Eigen::Vector3d* p_w) {
  Eigen::Vector3d b;
  if (!cam.unproject(Eigen::Vector2d(u, v), &b)) return -1.0;
  return planeDepth(T_w_c, b, p_w);
}

class TerrainScene {
 public:
  // The ground of `seed`, generated at the first call (a fraction of a second).
  static TerrainScene& get(Ground ground, std::uint64_t seed = 1) {
    static std::map<std::pair<Ground, std::uint64_t>, std::unique_ptr<TerrainScene>> scenes;
    std::unique_ptr<TerrainScene>& s = scenes[{ground, seed}];
    if (!s) s.reset(new TerrainScene(ground, seed));
    return *s;
  }
  static TerrainScene& flat(std::uint64_t seed = 1) { return get(Ground::kFlat, seed); }
  static TerrainScene& relief(std::uint64_t seed = 1) { return get(Ground::kRelief, seed); }

  const synth::Terrain& terrain() const { return *terrain_; }

  // The view from T_w_c through cam, its lens included, into img (resized to the camera).
  void render(const CameraModel& cam, const SE3& T_w_c, Image8* img) {
    img->resize(cam.width, cam.height);
    const Status s = rendererFor(cam).render(T_w_c, synth::FrameParams{}, img->view());
    if (!s) throw std::runtime_error("terrain scene: " + s.toString());
  }
  // The same through a pinhole camera of cam's intrinsics (its lens ignored).
  void renderPinhole(CameraModel cam, const SE3& T_w_c, Image8* img) {
    cam.distortion = DistortionModel::kNone;
    cam.d = {};
    render(cam, T_w_c, img);
  }

  // Distance along the camera-frame bearing f_c (any length) to the ground, or 0 on a miss.
  double depthAlong(const SE3& T_w_c, const Eigen::Vector3d& f_c) {
    const Eigen::Vector3d f = f_c.normalized();
    if (ground_ == Ground::kFlat) {
      const double z = planeDepth(T_w_c, f, nullptr);
      return z > 0.0 ? z / f.z() : 0.0;
    }
    const double t = rendererFor(probe_).castRay(T_w_c, f);
    return t > 0.0 ? t : 0.0;
  }

  // Grey level of the ground at world (x, y) metres, at the finest texel (for 2-D images).
  double radianceAt(double x_m, double y_m) const { return terrain_->radianceAt(x_m, y_m, 0.0f); }

 private:
  TerrainScene(Ground ground, std::uint64_t seed) : ground_(ground) {
    synth::TerrainConfig c;
    c.seed = seed;
    c.size_log2 = 11;
    c.texel_m = 0.005;
    c.flat = ground == Ground::kFlat;
    auto t = synth::Terrain::generate(c);
    if (!t) throw std::runtime_error("terrain scene: " + t.status().toString());
    terrain_ = std::move(*t);
    probe_.width = probe_.height = 2;
    probe_.fx = probe_.fy = 1.0;
  }

  synth::Renderer& rendererFor(const CameraModel& cam) {
    for (auto& [model, renderer] : renderers_) {
      if (model.width == cam.width && model.height == cam.height && model.fx == cam.fx && model.fy == cam.fy &&
          model.cx == cam.cx && model.cy == cam.cy && model.distortion == cam.distortion && model.d == cam.d) {
        return *renderer;
      }
    }
    auto r = synth::Renderer::create(*terrain_, cam);
    if (!r) throw std::runtime_error("terrain scene: " + r.status().toString());
    renderers_.emplace_back(cam, std::move(*r));
    return *renderers_.back().second;
  }

  Ground ground_;
  std::unique_ptr<synth::Terrain> terrain_;
  CameraModel probe_;  // a camera for the renderer that casts depthAlong's rays
  std::vector<std::pair<CameraModel, std::unique_ptr<synth::Renderer>>> renderers_;
};

// The flat ground of seed 1 through a pinhole camera (cam's lens ignored) and through cam's
// lens: the images the tracking tests fly over.
inline void renderGround(const CameraModel& cam, const SE3& T_w_c, Image8* img) {
  TerrainScene::flat().renderPinhole(cam, T_w_c, img);
}
inline void renderGroundDistorted(const CameraModel& cam, const SE3& T_w_c, Image8* img) {
  TerrainScene::flat().render(cam, T_w_c, img);
}

// A 752x480-like pinhole camera with its principal point off the centre.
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

// A pinhole camera of focal length f (pixels) with its principal point at the centre.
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

// A camera at `position` looking straight down (camera x = world x, camera z = world -z),
// then rotated by small roll/pitch/yaw (radians).
inline SE3 downwardPose(const Eigen::Vector3d& position, double roll = 0.0, double pitch = 0.0, double yaw = 0.0) {
  Eigen::Matrix3d R_w_down;
  R_w_down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_w_down *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                            Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return SE3(R, position);
}

}  // namespace flyvo::testsupport
