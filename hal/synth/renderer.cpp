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

#include "flyvo/camera/presets.h"
#include "flyvo/synth/synth.h"
#include "hash.h"

namespace flyvo::synth {

namespace {

constexpr int kLanes = 4;  // rays marched in lockstep, one per SIMD lane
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

inline std::uint8_t quantise(float v) { return static_cast<std::uint8_t>(std::min(255.0f, std::max(0.0f, v) + 0.5f)); }

inline float addNoise(float v, const FrameParams& p, std::size_t pixel) {
  if (p.read_noise_dn <= 0.0 && p.shot_dn_per_e <= 0.0) return v;
  const float var =
      static_cast<float>(p.read_noise_dn * p.read_noise_dn) + static_cast<float>(p.shot_dn_per_e) * std::max(0.0f, v);
  return v + std::sqrt(var) * detail::gaussianish(detail::hash(p.noise_key, pixel));
}

}  // namespace

CameraModel defaultCamera() { return eurocCam0(); }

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
                                          ") cannot be unprojected with the " + distortionModelName(camera.distortion) +
                                          " model");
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
  return g
      .tiles[static_cast<std::size_t>(ty) * static_cast<std::size_t>(g.tiles_per_side) + static_cast<std::size_t>(tx)];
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
  const auto wrap = [&](double x) { return x - g.period_m * static_cast<double>(detail::floorToInt(x / g.period_m)); };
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

// One ray's set-up, before it goes into a SIMD lane.
struct Ray {
  float du, dv, dz;      // per metre along the ray: cells, cells, metres
  float inv_du, inv_dv;  // 0 where du (dv) is 0
  float dxy;             // horizontal metres per metre along the ray
  float max_step;        // keeps a step within one slope tile sideways
  float max_fine_step;   // keeps a fall within one fine block sideways
  float t;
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
}

// Four rays per SIMD vector (GCC/Clang vector extensions: SSE2 on x86-64, NEON on ARM). Every
// lane does exactly the IEEE operations, in the same order, that one scalar ray would, so the
// bits do not depend on the vector width. Masks are 0 / -1 per lane.
using v4f = float __attribute__((vector_size(16)));
using v4i = std::int32_t __attribute__((vector_size(16)));
static_assert(kLanes == 4, "one ray per lane of v4f");

inline v4f splat(float x) { return v4f{x, x, x, x}; }
inline v4i splatI(std::int32_t x) { return v4i{x, x, x, x}; }
inline v4i floorV(v4f x) {
  const v4i i = __builtin_convertvector(x, v4i);
  return i + (__builtin_convertvector(i, v4f) > x);  // true is -1
}
inline v4f minV(v4f a, v4f b) { return b < a ? b : a; }  // std::min's choice
inline v4f maxV(v4f a, v4f b) { return a < b ? b : a; }  // std::max's choice
inline bool anyV(v4i m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }
inline v4f gatherF(const float* base, v4i index) {
  return v4f{base[index[0]], base[index[1]], base[index[2]], base[index[3]]};
}
inline v4i tileIndex(const detail::MarchGrid& g, v4i iu, v4i iv) {
  return ((iv >> g.tile_cells_log2) & g.tile_mask) * g.tiles_per_side + ((iu >> g.tile_cells_log2) & g.tile_mask);
}
inline v4i fineIndex(const detail::MarchGrid& g, v4i iu, v4i iv) {
  return ((iv >> g.fine_log2) & g.fine_mask) * g.fine_per_side + ((iu >> g.fine_log2) & g.fine_mask);
}

// Up to kLanes rays (d: 3 floats each, world frame) from the frame's origin; t_out < 0 = miss.
void marchLanes(const detail::MarchGrid& g, const FrameRays& f, const float* d, int n, float* t_out) {
  Ray r[kLanes] = {};
  for (int l = 0; l < kLanes; ++l) {
    if (l < n) {
      startRay(g, f, d + 3 * l, &r[l]);
    } else {
      r[l].done = true;  // padding: all zeros, never active
    }
  }
  v4f t, du, dv, dz, inv_du, inv_dv, dxy, max_step, max_fine;
  v4i done;
  for (int l = 0; l < kLanes; ++l) {
    t[l] = r[l].t;
    du[l] = r[l].du;
    dv[l] = r[l].dv;
    dz[l] = r[l].dz;
    inv_du[l] = r[l].inv_du;
    inv_dv[l] = r[l].inv_dv;
    dxy[l] = r[l].dxy;
    max_step[l] = r[l].max_step;
    max_fine[l] = r[l].max_fine_step;
    done[l] = r[l].done ? -1 : 0;
  }
  const v4f zero = splat(0.0f);
  const v4f fu = splat(f.u), fv = splat(f.v), fz0 = splat(f.z);
  const v4f neg_dz = -dz;
  const v4i falls = ~done & (dz < zero);
  // Fall through the free air above the local ceilings, coarse then fine, reading only the
  // small tables; a ceiling holds within one tile (block) sideways, which the caps guarantee.
  v4i falling = falls;
  for (int i = 0; i < 8 && anyV(falling); ++i) {
    const v4i ti = tileIndex(g, floorV(fu + t * du), floorV(fv + t * dv));
    v4f ceiling;
    for (int l = 0; l < kLanes; ++l) ceiling[l] = g.tiles[ti[l]].ceiling;
    const v4f z = fz0 + t * dz;
    const v4i fall = falling & (z > ceiling);
    const v4f drop = minV((z - ceiling) / neg_dz, max_step);
    t = fall ? t + drop : t;
    falling = fall & ~(drop < splat(1e-3f));
  }
  falling = falls;
  for (int i = 0; i < 8 && anyV(falling); ++i) {
    const v4f ceiling = gatherF(g.fine_ceiling, fineIndex(g, floorV(fu + t * du), floorV(fv + t * dv)));
    const v4f z = fz0 + t * dz;
    const v4i fall = falling & (z > ceiling);
    const v4f drop = minV((z - ceiling) / neg_dz, max_fine);
    t = fall ? t + drop : t;
    falling = fall & ~(drop < splat(1e-4f));
  }

  v4f result = splat(-1.0f);
  v4i steps = splatI(0);
  v4i active = ~done;
  const v4i hmask = splatI(g.hmask);
  while (anyV(active)) {
    const v4f u = fu + t * du, v = fv + t * dv;
    const v4i iu = floorV(u), iv = floorV(v);
    const v4f a = u - __builtin_convertvector(iu, v4f), b = v - __builtin_convertvector(iv, v4f);
    const v4i row0 = (iv & hmask) * g.hsize, row1 = ((iv + 1) & hmask) * g.hsize;
    const v4i x0 = iu & hmask, x1 = (iu + 1) & hmask;
    const v4f h00 = gatherF(g.height, row0 + x0), h10 = gatherF(g.height, row0 + x1);
    const v4f h01 = gatherF(g.height, row1 + x0), h11 = gatherF(g.height, row1 + x1);
    const v4f ga = h10 - h00, gb = h01 - h00, gab = (h11 - h01) - ga;
    const v4f z = fz0 + t * dz;
    const v4f fz = z - (h00 + ga * a + gb * b + gab * (a * b));
    // Under the ground at the first lookup, or lost.
    const v4i miss = active & (((steps == splatI(0)) & (fz < zero)) | (steps >= splatI(kMaxSteps)));
    active &= ~miss;
    steps = active ? steps + 1 : steps;
    // On the surface to rounding (the steps below never pass it).
    const v4i touch = active & ~(fz > zero);
    result = touch ? t : result;
    active &= ~touch;
    // Inside this cell f(t + s) = fz + p s + q s^2 exactly; its first positive root is the hit
    // if it comes before the ray leaves the cell (s_exit).
    const v4f p = dz - (ga * du + gb * dv + gab * (a * dv + b * du));
    const v4f q = -gab * (du * dv);
    v4f s_exit = splat(kMaxRangeM);
    s_exit = du > zero ? (1.0f - a) * inv_du : s_exit;
    s_exit = du < zero ? -a * inv_du : s_exit;
    s_exit = dv > zero ? minV(s_exit, (1.0f - b) * inv_dv) : s_exit;
    s_exit = dv < zero ? minV(s_exit, -b * inv_dv) : s_exit;
    const v4f disc = p * p - 4.0f * q * fz;
    // 2 fz / (-p + sqrt(disc)) is the smallest positive root whenever the denominator is
    // positive (q of either sign, or 0), and there is none otherwise.
    v4f root = zero;
    for (int l = 0; l < kLanes; ++l) root[l] = disc[l] >= 0.0f ? std::sqrt(disc[l]) : 0.0f;
    const v4f den = root - p;
    const v4f s = 2.0f * fz / den;
    const v4i solved = active & (disc >= zero) & (den > zero) & (s <= s_exit);
    result = solved ? t + s : result;
    active &= ~solved;
    // No root in the cell: the longest safe step.
    const v4i ti = tileIndex(g, iu, iv);
    v4f slope, ceiling;
    for (int l = 0; l < kLanes; ++l) {
      slope[l] = g.tiles[ti[l]].slope;
      ceiling[l] = g.tiles[ti[l]].ceiling;
    }
    const v4f rate = neg_dz + slope * dxy;
    v4f step = rate > splat(1e-9f) ? fz / rate : max_step;
    // Above every surface point nearby, the ray may instead fall straight to that ceiling.
    step = (z > ceiling) & (dz < zero) ? maxV(step, (z - ceiling) / neg_dz) : step;
    step = minV(step, max_step);
    const v4f fine = gatherF(g.fine_ceiling, fineIndex(g, iu, iv));
    step = (z > fine) & (dz < zero) ? maxV(step, minV((z - fine) / neg_dz, max_fine)) : step;
    // The rest of this cell is free; the nudge (a few ulps of t) carries the ray into the next.
    step = maxV(step, s_exit + 1e-5f + 2.5e-7f * t);
    t = active ? t + step : t;
    active &= ~(t > splat(kMaxRangeM));
  }
  for (int l = 0; l < n; ++l) t_out[l] = result[l];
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
  return castBearing(T_w_c, b, hit_w);
}

double Renderer::castRay(const SE3& T_w_c, const Eigen::Vector3d& bearing_c, Eigen::Vector3d* hit_w) const {
  if (!(bearing_c.norm() > 0.0)) return -1.0;
  const Eigen::Vector3f b = bearing_c.normalized().cast<float>();
  return castBearing(T_w_c, b.data(), hit_w);
}

double Renderer::castBearing(const SE3& T_w_c, const float* bearing_c, Eigen::Vector3d* hit_w) const {
  const FrameRays f = frameRays(grid_, T_w_c);
  float d[3];
  rotate(f, bearing_c, d);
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
void Renderer::renderRows(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image, ImageViewT<float> depth,
                          int row_begin, int row_end) {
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

Status Renderer::render(const SE3& T_w_c, const FrameParams& params, MutableImageView8 image, ImageViewT<float> depth,
                        int row_begin, int row_end) {
  if (Status s = checkViews(image, depth); !s) return s;
  if (row_end < 0) row_end = camera_.height;
  if (row_begin < 0 || row_begin > row_end || row_end > camera_.height) {
    return Status(Errc::kInvalid, "synth render: rows [" + std::to_string(row_begin) + ", " + std::to_string(row_end) +
                                      ") are outside [0, " + std::to_string(camera_.height) + ")");
  }
  renderRows<false>(T_w_c, params, image, depth, row_begin, row_end);
  return Status::ok();
}

Status Renderer::renderBlurred(const SE3* T_w_c, int count, const FrameParams& params, MutableImageView8 image,
                               ImageViewT<float> depth) {
  if (Status s = checkViews(image, depth); !s) return s;
  if (T_w_c == nullptr || count < 1 || count > kMaxBlurSamples) {
    return Status(Errc::kInvalid, "synth renderBlurred: " + std::to_string(count) + " poses, need 1 to " +
                                      std::to_string(kMaxBlurSamples));
  }
  std::fill(accum_.begin(), accum_.end(), 0.0f);
  for (int i = 0; i < count; ++i) {
    renderRows<true>(T_w_c[i], params, image, i == count / 2 ? depth : ImageViewT<float>{}, 0, camera_.height);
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
