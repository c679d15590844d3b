// Per-pixel ray casting against the terrain's height field.
//
// A ray o + t d is above the surface while f(t) = o_z + t d_z - h(o_xy + t d_xy) > 0. With
// |grad h| <= L, f falls no faster than (-d_z + L |d_xy|), so stepping by f / that rate can
// never pass through the surface (no tunnelling through rocks or crater rims). L and a height
// ceiling come from the slope tile around the ray (valid for one tile sideways), so steps are
// long over gentle ground; above the ceiling the ray may drop straight to it. Once within
// 5 cm of the surface, secant steps finish the root to 0.1 mm. Rays are marched 8 at a time
// in lockstep, which hides the latency of each ray's dependent height lookups. Texture is prefiltered with
// the mip chain at the pixel's ground footprint, so there is no aliasing at any altitude.

#include <algorithm>
#include <cmath>
#include <cstring>

#include "flyvo/synth/synth.h"
#include "hash.h"

namespace flyvo::synth {

namespace {

constexpr int kMaxSteps = 160;
constexpr double kSwitchToSecantM = 0.05;
constexpr double kToleranceM = 1e-4;
constexpr double kMaxRangeM = 500.0;

// log2 to ~0.01 for the mip level: exponent bits plus a quadratic in the mantissa. Cheaper
// than libm and the same on every IEEE platform.
inline float fastLog2(float v) {
  if (!(v > 0.0f)) return -126.0f;
  std::uint32_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  const float e = static_cast<float>(static_cast<int>((bits >> 23) & 0xff) - 127);
  bits = (bits & 0x007fffffu) | 0x3f800000u;
  float m;
  std::memcpy(&m, &bits, sizeof(m));  // mantissa in [1, 2)
  return e + (-0.34655f * m + 2.03965f) * m - 1.6931f;
}

inline std::uint8_t quantise(float v) {
  return static_cast<std::uint8_t>(std::min(255.0f, std::max(0.0f, v) + 0.5f));
}

inline float addNoise(float v, const FrameParams& p, std::size_t pixel) {
  if (p.read_noise_dn <= 0.0 && p.shot_dn_per_e <= 0.0) return v;
  const float var = static_cast<float>(p.read_noise_dn * p.read_noise_dn) +
                    static_cast<float>(p.shot_dn_per_e) * std::max(0.0f, v);
  return v + std::sqrt(var) * detail::gaussianish(detail::hash(p.noise_key, pixel));
}

}  // namespace

CameraModel defaultCamera() {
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

Renderer::Renderer(const Terrain& terrain, const CameraModel& camera) : terrain_(terrain), camera_(camera) {}

Result<std::unique_ptr<Renderer>> Renderer::create(const Terrain& terrain, const CameraModel& camera) {
  if (Status s = camera.validate(); !s) return Status(s.code(), "synth renderer: " + s.message());
  std::unique_ptr<Renderer> r(new Renderer(terrain, camera));
  const int w = camera.width, h = camera.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  r->bearings_.resize(3 * n);
  r->footprint_.resize(n);
  r->accum_.resize(n);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Eigen::Vector3d b;
      if (!camera.unproject(Eigen::Vector2d(x, y), &b) || !(b.z() > 0.0)) {
        return Status(Errc::kInvalid, "synth renderer: pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                                          ") cannot be unprojected with the " +
                                          distortionModelName(camera.distortion) + " model");
      }
      float* o = r->bearings_.data() + 3 * (static_cast<std::size_t>(y) * w + x);
      o[0] = static_cast<float>(b.x());
      o[1] = static_cast<float>(b.y());
      o[2] = static_cast<float>(b.z());
    }
  }
  // Angular size of each pixel: the larger of the steps to the next pixel in x and in y
  // (backward at the last column/row), so the mip level never under-filters.
  const auto bearing = [&](int x, int y) {
    const float* b = r->bearings_.data() + 3 * (static_cast<std::size_t>(y) * w + x);
    return Eigen::Vector3f(b[0], b[1], b[2]);
  };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int xn = x + 1 < w ? x + 1 : x - 1;
      const int yn = y + 1 < h ? y + 1 : y - 1;
      const float ax = (bearing(xn, y) - bearing(x, y)).norm();
      const float ay = (bearing(x, yn) - bearing(x, y)).norm();
      r->footprint_[static_cast<std::size_t>(y) * w + x] = std::max(ax, ay);
    }
  }
  return r;
}

namespace {

// One ray's marching state; several are stepped in lockstep so that their (latency-bound)
// dependency chains overlap in the CPU.
struct RayState {
  double ox, oy, oz, dx, dy, dz, dxy, max_step;
  double t, t_prev, f_prev;
  int step;
  bool done;
  double result;
};

inline void startRay(const Terrain& T, double top, double tile_m, double max_slope, const Eigen::Vector3d& o,
                     const double* d, RayState* r) {
  r->ox = o.x();
  r->oy = o.y();
  r->oz = o.z();
  r->dx = d[0];
  r->dy = d[1];
  r->dz = d[2];
  r->dxy = std::sqrt(d[0] * d[0] + d[1] * d[1]);
  r->t_prev = -1.0;
  r->f_prev = 0.0;
  r->step = 0;
  r->done = false;
  r->result = -1.0;
  r->t = 0.0;
  (void)T;
  if (!(-r->dz + max_slope * r->dxy > 1e-9)) {
    r->done = true;
    return;
  }
  if (r->oz > top) {
    if (!(r->dz < 0.0)) {
      r->done = true;
      return;
    }
    r->t = (r->oz - top) / -r->dz;
  }
  // A conservative step may not carry the ray further than one slope tile sideways, where
  // the local bound stops holding.
  r->max_step = r->dxy > 1e-12 ? tile_m / r->dxy : kMaxRangeM;
}

inline void stepRay(const Terrain& T, RayState* r) {
  const double t = r->t;
  const double px = r->ox + t * r->dx, py = r->oy + t * r->dy;
  const double f = r->oz + t * r->dz - T.heightAt(px, py);
  if ((r->step == 0 && f < 0.0) || r->step >= kMaxSteps) {  // under the ground, or lost
    r->done = true;
    return;
  }
  ++r->step;
  if (std::abs(f) < kToleranceM) {
    r->done = true;
    r->result = t;
    return;
  }
  double t_next;
  if ((f < kSwitchToSecantM && r->t_prev >= 0.0 && r->f_prev > f) || f < 0.0) {
    // Secant, or, after a secant step went under the surface, regula falsi on the bracket.
    t_next = t - f * (t - r->t_prev) / (f - r->f_prev);
  } else {
    double slope, ceiling;
    T.localBounds(px, py, &slope, &ceiling);
    const double rate = -r->dz + slope * r->dxy;
    double step = rate > 1e-9 ? f / rate : r->max_step;
    // Above every surface point nearby, the ray may instead fall straight to that ceiling.
    const double z = r->oz + t * r->dz;
    if (z > ceiling && r->dz < 0.0) step = std::max(step, (z - ceiling) / -r->dz);
    t_next = t + std::min(step, r->max_step);
  }
  r->t_prev = t;
  r->f_prev = f;
  r->t = t_next;
  if (t_next > kMaxRangeM) r->done = true;
}

}  // namespace

double Renderer::march(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  RayState r;
  const double dd[3] = {d.x(), d.y(), d.z()};
  startRay(terrain_, terrain_.max_h_ + 1e-3, terrain_.tile_m_, terrain_.max_slope_, o, dd, &r);
  while (!r.done) stepRay(terrain_, &r);
  return r.result;
}

void Renderer::marchLanes(const Eigen::Vector3d& o, const double* d, int n, double* t_out) const {
  RayState r[kLanes];
  const double top = terrain_.max_h_ + 1e-3;
  for (int l = 0; l < n; ++l) startRay(terrain_, top, terrain_.tile_m_, terrain_.max_slope_, o, d + 3 * l, &r[l]);
  bool active = true;
  while (active) {
    active = false;
    for (int l = 0; l < n; ++l) {
      if (!r[l].done) {
        stepRay(terrain_, &r[l]);
        active = true;
      }
    }
  }
  for (int l = 0; l < n; ++l) t_out[l] = r[l].result;
}

double Renderer::castPixel(const SE3& T_w_c, int x, int y, Eigen::Vector3d* hit_w) const {
  if (x < 0 || y < 0 || x >= camera_.width || y >= camera_.height) return -1.0;
  const float* b = bearings_.data() + 3 * (static_cast<std::size_t>(y) * camera_.width + x);
  const Eigen::Vector3d d = T_w_c.unitQuaternion() * Eigen::Vector3d(b[0], b[1], b[2]);
  const double t = march(T_w_c.translation(), d);
  if (t >= 0.0 && hit_w != nullptr) *hit_w = T_w_c.translation() + t * d;
  return t;
}

Status Renderer::checkViews(MutableImageView8 image, ImageViewT<float> depth) const {
  if (image.data == nullptr || image.width != camera_.width || image.height != camera_.height ||
      image.stride < image.width) {
    return Status(Errc::kInvalid, "synth render: image is " + std::to_string(image.width) + "x" +
                                      std::to_string(image.height) + ", the camera is " +
                                      std::to_string(camera_.width) + "x" + std::to_string(camera_.height));
  }
  if (depth.data != nullptr &&
      (depth.width != camera_.width || depth.height != camera_.height || depth.stride < depth.width)) {
    return Status(Errc::kInvalid, "synth render: depth map is " + std::to_string(depth.width) + "x" +
                                      std::to_string(depth.height) + ", the camera is " +
                                      std::to_string(camera_.width) + "x" + std::to_string(camera_.height));
  }
  return Status::ok();
}

template <bool kAccumulate>
void Renderer::renderRows(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image,
                          ImageViewT<float> depth, int row_begin, int row_end) {
  const Eigen::Matrix3d R = T_w_c.rotationMatrix();
  const Eigen::Vector3d o = T_w_c.translation();
  const int w = camera_.width;
  const float gain = static_cast<float>(params.gain);
  const double inv_texel = terrain_.inv_texel_;
  double dirs[3 * kLanes];
  double ts[kLanes];
  for (int y = row_begin; y < row_end; ++y) {
    const std::size_t row0 = static_cast<std::size_t>(y) * w;
    for (int x0 = 0; x0 < w; x0 += kLanes) {
      const int n = std::min(kLanes, w - x0);
      for (int l = 0; l < n; ++l) {
        const float* b = bearings_.data() + 3 * (row0 + static_cast<std::size_t>(x0 + l));
        const Eigen::Vector3d d = R * Eigen::Vector3d(b[0], b[1], b[2]);
        dirs[3 * l] = d.x();
        dirs[3 * l + 1] = d.y();
        dirs[3 * l + 2] = d.z();
      }
      marchLanes(o, dirs, n, ts);
      for (int l = 0; l < n; ++l) {
        const int x = x0 + l;
        const std::size_t p = row0 + static_cast<std::size_t>(x);
        const double t = ts[l];
        const double* d = dirs + 3 * l;
        float v = params.sky_dn;
        float z = 0.0f;
        if (t >= 0.0) {
          const double hx = o.x() + t * d[0], hy = o.y() + t * d[1];
          // Ground footprint of the pixel, taking the ground as locally level.
          const double foot_m = t * static_cast<double>(footprint_[p]) / std::max(0.2, -d[2]);
          const float lod = fastLog2(static_cast<float>(foot_m * inv_texel));
          v = terrain_.radianceAt(hx, hy, lod);
          z = static_cast<float>(t * static_cast<double>(bearings_[3 * p + 2]));
        }
        if constexpr (kAccumulate) {
          accum_[p] += v * gain;
        } else {
          image.row(y)[x] = quantise(addNoise(v * gain, params, p));
        }
        if (depth.data != nullptr) depth.row(y)[x] = z;
      }
    }
  }
}

Status Renderer::render(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image,
                        ImageViewT<float> depth, int row_begin, int row_end) {
  if (Status s = checkViews(image, depth); !s) return s;
  if (row_end < 0) row_end = camera_.height;
  if (row_begin < 0 || row_begin > row_end || row_end > camera_.height) {
    return Status(Errc::kInvalid, "synth render: rows [" + std::to_string(row_begin) + ", " +
                                      std::to_string(row_end) + ") are outside [0, " +
                                      std::to_string(camera_.height) + ")");
  }
  renderRows<false>(T_w_c, params, image, depth, row_begin, row_end);
  return Status::ok();
}

Status Renderer::renderBlurred(const SE3* T_w_c, int count, const FrameParams& params,
                               MutableImageView8 image, ImageViewT<float> depth) {
  if (Status s = checkViews(image, depth); !s) return s;
  if (T_w_c == nullptr || count < 1 || count > kMaxBlurSamples) {
    return Status(Errc::kInvalid, "synth renderBlurred: " + std::to_string(count) + " poses, need 1 to " +
                                      std::to_string(kMaxBlurSamples));
  }
  std::fill(accum_.begin(), accum_.end(), 0.0f);
  for (int i = 0; i < count; ++i) {
    renderRows<true>(T_w_c[i], params, image, i == count / 2 ? depth : ImageViewT<float>{}, 0,
                     camera_.height);
  }
  const float inv = 1.0f / static_cast<float>(count);
  const int w = camera_.width;
  for (int y = 0; y < camera_.height; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * w + x;
      image.row(y)[x] = quantise(addNoise(accum_[p] * inv, params, p));
    }
  }
  return Status::ok();
}

}  // namespace flyvo::synth
