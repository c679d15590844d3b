#pragma once
// A relocalisation map built from rendered terrain, shared by the relocaliser test and its
// benchmark: keyframes along a scenario, each with map points at FAST corners whose world
// positions come from the renderer's exact depth.

#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "flyvo/core/image.h"
#include "flyvo/reloc/relocaliser.h"
#include "flyvo/synth/synth.h"

namespace flyvo::reloc::testing {

// The default synthetic camera without its distortion: the component tests render and
// relocalise through it (the relocaliser takes any camera model; the tracker hands it its own).
inline CameraModel pinholeCamera() {
  CameraModel c = synth::defaultCamera();
  c.distortion = DistortionModel::kNone;
  c.d = {};
  return c;
}

struct RenderedKeyframe {
  double t_s = 0.0;
  SE3 T_w_c;
  Image8 image;
  std::vector<Eigen::Vector2f> px;
  std::vector<Eigen::Vector3d> p_w;
};

// A rendered world: terrain, renderer and scratch for one frame at a time.
class World {
 public:
  static std::unique_ptr<World> make(std::uint64_t seed, const CameraModel& camera) {
    synth::TerrainConfig tc;
    tc.seed = seed;
    auto terrain = synth::Terrain::generate(tc);
    if (!terrain) return nullptr;
    auto renderer = synth::Renderer::create(**terrain, camera);
    if (!renderer) return nullptr;
    std::unique_ptr<World> w(new World());
    w->terrain_ = std::move(*terrain);
    w->renderer_ = std::move(*renderer);
    w->camera_ = camera;
    w->image_.resize(camera.width, camera.height);
    w->depth_.resize(camera.width, camera.height);
    return w;
  }

  // Renders the view from T_w_c; the returned view stays valid until the next render.
  bool render(const SE3& T_w_c, ImageView8* out, bool with_depth = false) {
    const Status s =
        renderer_->render(T_w_c, synth::FrameParams{}, image_.view(), with_depth ? depth_.view() : ImageViewT<float>{});
    *out = image_.view().asConst();
    return s.isOk();
  }

  // A keyframe at T_w_c with up to `max_points` map points: FAST corners, the strongest per
  // 24 px cell (spread over the image like the tracker's grid detector), lifted to 3-D
  // through the rendered z-depth at their pixel centres (and the lens model, if any), so the
  // map is exact.
  bool keyframe(double t_s, const SE3& T_w_c, int max_points, RenderedKeyframe* kf) {
    ImageView8 v;
    if (!render(T_w_c, &v, true)) return false;
    liftKeyframe(camera_, t_s, T_w_c, image_, depth_, max_points, kf);
    return true;
  }

  // The last render's z-depth (m), valid after render(..., with_depth = true).
  const ImageT<float>& depth() const { return depth_; }

  // keyframe() from an image and its z-depth rendered at T_w_c.
  static void liftKeyframe(const CameraModel& camera, double t_s, const SE3& T_w_c, const Image8& image,
                           const ImageT<float>& depth, int max_points, RenderedKeyframe* kf) {
    kf->t_s = t_s;
    kf->T_w_c = T_w_c;
    kf->image = image;
    kf->px.clear();
    kf->p_w.clear();
    const cv::Mat mat(camera.height, camera.width, CV_8UC1, const_cast<std::uint8_t*>(image.data()));
    std::vector<cv::KeyPoint> corners;
    cv::FAST(mat, corners, 20, true);
    constexpr int kCell = 24;
    const int gw = (camera.width + kCell - 1) / kCell;
    const int gh = (camera.height + kCell - 1) / kCell;
    std::vector<int> best(static_cast<std::size_t>(gw * gh), -1);
    for (std::size_t i = 0; i < corners.size(); ++i) {
      const int cell = static_cast<int>(corners[i].pt.y) / kCell * gw + static_cast<int>(corners[i].pt.x) / kCell;
      int& b = best[static_cast<std::size_t>(cell)];
      if (b < 0 || corners[i].response > corners[static_cast<std::size_t>(b)].response) b = static_cast<int>(i);
    }
    std::vector<int> chosen;
    for (int b : best)
      if (b >= 0) chosen.push_back(b);
    std::sort(chosen.begin(), chosen.end(), [&](int a, int b) {
      return corners[static_cast<std::size_t>(a)].response > corners[static_cast<std::size_t>(b)].response;
    });
    for (int c : chosen) {
      if (static_cast<int>(kf->px.size()) >= max_points) break;
      const int x = static_cast<int>(corners[static_cast<std::size_t>(c)].pt.x);
      const int y = static_cast<int>(corners[static_cast<std::size_t>(c)].pt.y);
      const double z = static_cast<double>(depth.view().at(x, y));
      if (!(z > 0.0)) continue;
      Eigen::Vector3d p_c((x - camera.cx) / camera.fx * z, (y - camera.cy) / camera.fy * z, z);
      if (camera.distortion != DistortionModel::kNone) {
        Eigen::Vector3d f;
        if (!camera.unproject(Eigen::Vector2d(x, y), &f) || !(f.z() > 0.0)) continue;
        p_c = f * (z / f.z());
      }
      kf->px.emplace_back(static_cast<float>(x), static_cast<float>(y));
      kf->p_w.push_back(T_w_c * p_c);
    }
  }

  const synth::Terrain& terrain() const { return *terrain_; }

 private:
  World() = default;
  std::unique_ptr<synth::Terrain> terrain_;
  std::unique_ptr<synth::Renderer> renderer_;
  CameraModel camera_;
  Image8 image_;
  ImageT<float> depth_;
};

}  // namespace flyvo::reloc::testing
