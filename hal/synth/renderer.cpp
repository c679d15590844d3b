// Per-pixel ray casting against the terrain's height field, in single precision.
//
// The ray origin is wrapped into the first terrain period once per frame and positions are
// kept in geometry-cell units, so float resolves ~5 um; every operation is IEEE + - * / sqrt
// (the library is built with -ffp-contract=off), so the bits are the same on x86 and ARM.
//
// A ray o + t d is above the surface while f(t) = o_z + t d_z - h(o_xy + t d_xy) > 0.
//  1. It first falls to the highest surface point of the slope tiles around it, reading only
//     the small per-tile table (no height lookups).
//  2. Then, at each step, it reads the one bilinear cell it is in. Along the ray the cell's
//     surface makes f a quadratic, solved exactly: a root inside the cell is the hit. With no
//     root, the rest of the cell is free, and so is a step of f / (-d_z + L |d_xy|) with L
//     the local bound of |grad h| (f cannot fall faster), or a fall to the local ceiling; the
//     ray takes the longest of these. Nothing can tunnel through a rock or a crater rim.
// Rays are stepped 8 at a time in lockstep, which hides the latency of each ray's dependent
// height lookups. Texture is prefiltered with the mip chain at the pixel's ground footprint,
// so there is no aliasing at any altitude.

#include <algorithm>
#include <cmath>
#include <cstring>

#include "flyvo/synth/synth.h"
#include "hash.h"

namespace flyvo::synth {

namespace {

constexpr int kLanes = 8;  // rays marched in lockstep
constexpr int kMaxSteps = 160;
constexpr float kMaxRangeM = 500.0f;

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
  if (terrain.mipLevels() > detail::MarchGrid::kMaxMips) {
    return Status(Errc::kInvalid, "synth renderer: the terrain has " + std::to_string(terrain.mipLevels()) +
                                      " mip levels, at most " + std::to_string(detail::MarchGrid::kMaxMips));
  }
  std::unique_ptr<Renderer> r(new Renderer(terrain, camera));
  detail::MarchGrid& g = r->grid_;
  g.height = terrain.height_.data();
  g.hsize = terrain.hsize_;
  g.hmask = terrain.hmask_;
  g.hcell_m = static_cast<float>(terrain.hcell_m_);
  g.tiles = terrain.tile_bound_.data();
  g.tiles_per_side = terrain.tiles_;
  g.tile_mask = terrain.tile_mask_;
  g.tile_cells_log2 = terrain.tile_cells_log2_;
  g.tile_m = static_cast<float>(terrain.tile_m_);
  g.fine_ceiling = terrain.fine_ceiling_.data();
  g.fine_per_side = terrain.fine_per_side_;
  g.fine_mask = terrain.fine_per_side_ - 1;
  g.fine_log2 = terrain.fine_log2_;
  g.fine_m = static_cast<float>(terrain.hcell_m_ * (1 << terrain.fine_log2_));
  g.top_m = static_cast<float>(terrain.max_h_ + 1e-3);
  g.max_slope = static_cast<float>(terrain.max_slope_);
  g.period_m = terrain.period_m_;
  g.inv_hcell = terrain.inv_hcell_;
  g.texels_per_cell = static_cast<float>(1 << terrain.config_.height_step_log2);
  g.texels_per_m = static_cast<float>(terrain.inv_texel_);
  g.mip_count = terrain.mipLevels();
  for (int l = 0; l < g.mip_count; ++l) {
    g.mip[l] = terrain.mips_[static_cast<std::size_t>(l)].texels.data();
    g.mip_size[l] = terrain.mips_[static_cast<std::size_t>(l)].size;
  }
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

inline int floorToIntF(float v) {
  const int i = static_cast<int>(v);
  return static_cast<float>(i) > v ? i - 1 : i;
}

inline const detail::TileBound& tileAt(const detail::MarchGrid& g, int iu, int iv) {
  const int tx = (iu >> g.tile_cells_log2) & g.tile_mask, ty = (iv >> g.tile_cells_log2) & g.tile_mask;
  return g.tiles[static_cast<std::size_t>(ty) * static_cast<std::size_t>(g.tiles_per_side) +
                 static_cast<std::size_t>(tx)];
}

inline float fineCeilingAt(const detail::MarchGrid& g, int iu, int iv) {
  const int bx = (iu >> g.fine_log2) & g.fine_mask, by = (iv >> g.fine_log2) & g.fine_mask;
  return g.fine_ceiling[static_cast<std::size_t>(by) * static_cast<std::size_t>(g.fine_per_side) +
                        static_cast<std::size_t>(bx)];
}

// The camera of one frame: origin wrapped into [0, period) and in cell units, rotation in
// float. Products are written out so their order (and bits) do not depend on the SIMD width.
struct FrameRays {
  float u = 0.0f, v = 0.0f, z = 0.0f;  // origin: cells, cells, metres
  float R[9] = {};                     // camera to world, row-major
};

FrameRays frameRays(const detail::MarchGrid& g, const SE3& T_w_c) {
  FrameRays f;
  const Eigen::Vector3d& o = T_w_c.translation();
  const auto wrap = [&](double x) {
    return x - g.period_m * static_cast<double>(detail::floorToInt(x / g.period_m));
  };
  f.u = static_cast<float>(wrap(o.x()) * g.inv_hcell);
  f.v = static_cast<float>(wrap(o.y()) * g.inv_hcell);
  f.z = static_cast<float>(o.z());
  const Eigen::Matrix3d R = T_w_c.rotationMatrix();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) f.R[3 * i + j] = static_cast<float>(R(i, j));
  }
  return f;
}

inline void rotate(const FrameRays& f, const float* b, float* d) {
  for (int i = 0; i < 3; ++i) d[i] = f.R[3 * i] * b[0] + f.R[3 * i + 1] * b[1] + f.R[3 * i + 2] * b[2];
}

// One ray's marching state; several are stepped in lockstep so that their (latency-bound)
// dependency chains overlap in the CPU.
struct Ray {
  float du, dv, dz;        // per metre along the ray: cells, cells, metres
  float inv_du, inv_dv;    // 0 where du (dv) is 0
  float dxy;               // horizontal metres per metre along the ray
  float max_step;          // keeps a step within one slope tile sideways
  float max_fine_step;     // keeps a fall within one fine block sideways
  float t;
  float result;
  int step;
  bool done;
};

inline void startRay(const detail::MarchGrid& g, const FrameRays& f, const float* d, Ray* r) {
  const auto inv_hcell = static_cast<float>(g.inv_hcell);
  r->du = d[0] * inv_hcell;
  r->dv = d[1] * inv_hcell;
  r->dz = d[2];
  r->inv_du = r->du != 0.0f ? 1.0f / r->du : 0.0f;
  r->inv_dv = r->dv != 0.0f ? 1.0f / r->dv : 0.0f;
  r->dxy = std::sqrt(d[0] * d[0] + d[1] * d[1]);
  r->t = 0.0f;
  r->result = -1.0f;
  r->step = 0;
  r->done = false;
  if (!(-r->dz + g.max_slope * r->dxy > 1e-9f)) {  // rises faster than any slope: never lands
    r->done = true;
    return;
  }
  if (f.z > g.top_m) {
    if (!(r->dz < 0.0f)) {
      r->done = true;
      return;
    }
    r->t = (f.z - g.top_m) / -r->dz;
  }
  r->max_step = r->dxy > 1e-12f ? g.tile_m / r->dxy : kMaxRangeM;
  r->max_fine_step = r->dxy > 1e-12f ? g.fine_m / r->dxy : kMaxRangeM;
  if (!(r->dz < 0.0f)) return;
  // Fall through the free air above the local ceilings, coarse then fine; a ceiling holds
  // within one tile (block) sideways, which the step caps guarantee.
  for (int i = 0; i < 8; ++i) {
    const detail::TileBound& b =
        tileAt(g, floorToIntF(f.u + r->t * r->du), floorToIntF(f.v + r->t * r->dv));
    const float z = f.z + r->t * r->dz;
    if (!(z > b.ceiling)) break;
    const float drop = std::min((z - b.ceiling) / -r->dz, r->max_step);
    r->t += drop;
    if (drop < 1e-3f) break;
  }
  for (int i = 0; i < 8; ++i) {
    const float c = fineCeilingAt(g, floorToIntF(f.u + r->t * r->du), floorToIntF(f.v + r->t * r->dv));
    const float z = f.z + r->t * r->dz;
    if (!(z > c)) break;
    const float drop = std::min((z - c) / -r->dz, r->max_fine_step);
    r->t += drop;
    if (drop < 1e-4f) break;
  }
}

inline void stepRay(const detail::MarchGrid& g, const FrameRays& f, Ray* r) {
  const float t = r->t;
  const float u = f.u + t * r->du, v = f.v + t * r->dv;
  const int iu = floorToIntF(u), iv = floorToIntF(v);
  const float a = u - static_cast<float>(iu), b = v - static_cast<float>(iv);
  const float* row0 = g.height + static_cast<std::size_t>(iv & g.hmask) * static_cast<std::size_t>(g.hsize);
  const float* row1 = g.height + static_cast<std::size_t>((iv + 1) & g.hmask) * static_cast<std::size_t>(g.hsize);
  const int x0 = iu & g.hmask, x1 = (iu + 1) & g.hmask;
  const float h00 = row0[x0], h10 = row0[x1], h01 = row1[x0], h11 = row1[x1];
  const float ga = h10 - h00, gb = h01 - h00, gab = (h11 - h01) - ga;
  const float z = f.z + t * r->dz;
  const float fz = z - (h00 + ga * a + gb * b + gab * (a * b));
  if ((r->step == 0 && fz < 0.0f) || r->step >= kMaxSteps) {  // under the ground, or lost
    r->done = true;
    return;
  }
  ++r->step;
  if (!(fz > 0.0f)) {  // on the surface to rounding (the steps below never pass it)
    r->done = true;
    r->result = t;
    return;
  }
  // Inside this cell f(t + s) = fz + p s + q s^2 exactly; its first positive root is the hit
  // if it comes before the ray leaves the cell (s_exit).
  const float p = r->dz - (ga * r->du + gb * r->dv + gab * (a * r->dv + b * r->du));
  const float q = -gab * (r->du * r->dv);
  float s_exit = kMaxRangeM;
  if (r->du > 0.0f) s_exit = (1.0f - a) * r->inv_du;
  if (r->du < 0.0f) s_exit = -a * r->inv_du;
  if (r->dv > 0.0f) s_exit = std::min(s_exit, (1.0f - b) * r->inv_dv);
  if (r->dv < 0.0f) s_exit = std::min(s_exit, -b * r->inv_dv);
  const float disc = p * p - 4.0f * q * fz;
  if (disc >= 0.0f) {
    // 2 fz / (-p + sqrt(disc)) is the smallest positive root whenever the denominator is
    // positive (q of either sign, or 0), and there is none otherwise.
    const float den = std::sqrt(disc) - p;
    if (den > 0.0f) {
      const float s = 2.0f * fz / den;
      if (s <= s_exit) {
        r->done = true;
        r->result = t + s;
        return;
      }
    }
  }
  const detail::TileBound& tb = tileAt(g, iu, iv);
  const float rate = -r->dz + tb.slope * r->dxy;
  float step = rate > 1e-9f ? fz / rate : r->max_step;
  // Above every surface point nearby, the ray may instead fall straight to that ceiling.
  if (z > tb.ceiling && r->dz < 0.0f) step = std::max(step, (z - tb.ceiling) / -r->dz);
  step = std::min(step, r->max_step);
  const float fine = fineCeilingAt(g, iu, iv);
  if (z > fine && r->dz < 0.0f) step = std::max(step, std::min((z - fine) / -r->dz, r->max_fine_step));
  // The rest of this cell is free; the nudge (a few ulps of t) carries the ray into the next.
  step = std::max(step, s_exit + 1e-5f + 2.5e-7f * t);
  r->t = t + step;
  if (r->t > kMaxRangeM) r->done = true;
}

// Up to kLanes rays (d: 3 floats each, world frame) from the frame's origin; t_out < 0 = miss.
void marchLanes(const detail::MarchGrid& g, const FrameRays& f, const float* d, int n, float* t_out) {
  Ray r[kLanes];
  for (int l = 0; l < n; ++l) startRay(g, f, d + 3 * l, &r[l]);
  bool active = true;
  while (active) {
    active = false;
    for (int l = 0; l < n; ++l) {
      if (!r[l].done) {
        stepRay(g, f, &r[l]);
        active = true;
      }
    }
  }
  for (int l = 0; l < n; ++l) t_out[l] = r[l].result;
}

inline float bilinearTexel(const detail::MarchGrid& g, int level, float xt, float yt) {
  // Level-l texel j covers level-0 texels [j 2^l, (j+1) 2^l), so its centre sits at
  // (j 2^l + (2^l - 1) / 2) texels.
  const float inv_scale = 1.0f / static_cast<float>(1 << level);  // exact: a power of two
  const float off = 0.5f - 0.5f * inv_scale;
  const float u = xt * inv_scale - off, v = yt * inv_scale - off;
  const int iu = floorToIntF(u), iv = floorToIntF(v);
  const float ax = u - static_cast<float>(iu), ay = v - static_cast<float>(iv);
  const int size = g.mip_size[level], mask = size - 1;
  const int x0 = iu & mask, x1 = (iu + 1) & mask;
  const std::uint8_t* r0 = g.mip[level] + static_cast<std::size_t>(iv & mask) * static_cast<std::size_t>(size);
  const std::uint8_t* r1 = g.mip[level] + static_cast<std::size_t>((iv + 1) & mask) * static_cast<std::size_t>(size);
  const float top = static_cast<float>(r0[x0]) + ax * static_cast<float>(r0[x1] - r0[x0]);
  const float bottom = static_cast<float>(r1[x0]) + ax * static_cast<float>(r1[x1] - r1[x0]);
  return top + ay * (bottom - top);
}

// Trilinear radiance at level-0 texel coordinates; lod = log2(footprint / texel).
inline float radiance(const detail::MarchGrid& g, float xt, float yt, float lod) {
  const int last = g.mip_count - 1;
  if (!(lod > 0.0f)) return bilinearTexel(g, 0, xt, yt);
  if (lod >= static_cast<float>(last)) return bilinearTexel(g, last, xt, yt);
  const int l0 = static_cast<int>(lod);
  const float w = lod - static_cast<float>(l0);
  const float a = bilinearTexel(g, l0, xt, yt);
  const float b = bilinearTexel(g, l0 + 1, xt, yt);
  return a + w * (b - a);
}

}  // namespace

double Renderer::castPixel(const SE3& T_w_c, int x, int y, Eigen::Vector3d* hit_w) const {
  if (x < 0 || y < 0 || x >= camera_.width || y >= camera_.height) return -1.0;
  const float* b = bearings_.data() + 3 * (static_cast<std::size_t>(y) * camera_.width + x);
  const FrameRays f = frameRays(grid_, T_w_c);
  float d[3];
  rotate(f, b, d);
  float t = -1.0f;
  marchLanes(grid_, f, d, 1, &t);
  if (t >= 0.0f && hit_w != nullptr) {
    *hit_w = T_w_c.translation() + static_cast<double>(t) * Eigen::Vector3d(d[0], d[1], d[2]);
  }
  return static_cast<double>(t);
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
  const FrameRays f = frameRays(grid_, T_w_c);
  const int w = camera_.width;
  const float gain = static_cast<float>(params.gain);
  const float texels_per_cell = grid_.texels_per_cell, texels_per_m = grid_.texels_per_m;
  const auto inv_hcell = static_cast<float>(grid_.inv_hcell);
  float dirs[3 * kLanes];
  float ts[kLanes];
  for (int y = row_begin; y < row_end; ++y) {
    const std::size_t row0 = static_cast<std::size_t>(y) * w;
    for (int x0 = 0; x0 < w; x0 += kLanes) {
      const int n = std::min(kLanes, w - x0);
      for (int l = 0; l < n; ++l) {
        rotate(f, bearings_.data() + 3 * (row0 + static_cast<std::size_t>(x0 + l)), dirs + 3 * l);
      }
      marchLanes(grid_, f, dirs, n, ts);
      for (int l = 0; l < n; ++l) {
        const int x = x0 + l;
        const std::size_t p = row0 + static_cast<std::size_t>(x);
        const float t = ts[l];
        const float* d = dirs + 3 * l;
        float v = params.sky_dn;
        float z = 0.0f;
        if (t >= 0.0f) {
          const float xt = (f.u + t * (d[0] * inv_hcell)) * texels_per_cell;
          const float yt = (f.v + t * (d[1] * inv_hcell)) * texels_per_cell;
          // Ground footprint of the pixel in texels, taking the ground as locally level.
          const float foot = t * footprint_[p] / std::max(0.2f, -d[2]) * texels_per_m;
          v = radiance(grid_, xt, yt, fastLog2(foot));
          z = t * bearings_[3 * p + 2];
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
