// Procedural Mars-analogue terrain. The generator uses only integer hashing and + - * / sqrt
// on IEEE floats (the library is built with -ffp-contract=off), so a seed gives the same bits
// on every platform. Noise lattices and feature positions wrap with the tile, so the tile
// repeats seamlessly.

#include <algorithm>
#include <cmath>
#include <thread>

#include "flyvo/synth/synth.h"
#include "hash.h"

namespace flyvo::synth {

Status TerrainConfig::validate() const {
  if (size_log2 < 6 || size_log2 > 14) {
    return Status(Errc::kInvalid, "terrain.size_log2 = " + std::to_string(size_log2) +
                                      ": must be in [6, 14] (64 to 16384 texels per side)");
  }
  if (!(texel_m >= 0.001 && texel_m <= 0.5)) {
    return Status(Errc::kInvalid, "terrain.texel_m = " + std::to_string(texel_m) + ": must be in [0.001, 0.5] m");
  }
  if (height_step_log2 < 0 || height_step_log2 > 4 || height_step_log2 >= size_log2) {
    return Status(Errc::kInvalid,
                  "terrain.height_step_log2 = " + std::to_string(height_step_log2) + ": must be in [0, 4]");
  }
  if (!(relief_m >= 0.0 && relief_m <= 50.0)) {
    return Status(Errc::kInvalid, "terrain.relief_m = " + std::to_string(relief_m) + ": must be in [0, 50] m");
  }
  if (!(crater_density >= 0.0 && crater_density <= 100.0)) {
    return Status(Errc::kInvalid,
                  "terrain.crater_density = " + std::to_string(crater_density) + ": must be in [0, 100]");
  }
  if (!(rock_density >= 0.0 && rock_density <= 100.0)) {
    return Status(Errc::kInvalid, "terrain.rock_density = " + std::to_string(rock_density) + ": must be in [0, 100]");
  }
  if (!(max_rock_radius_m >= 0.0 && max_rock_radius_m <= 10.0)) {
    return Status(Errc::kInvalid,
                  "terrain.max_rock_radius_m = " + std::to_string(max_rock_radius_m) + ": must be in [0, 10] m");
  }
  if (!(albedo_contrast > 0.0 && albedo_contrast <= 4.0)) {
    return Status(Errc::kInvalid,
                  "terrain.albedo_contrast = " + std::to_string(albedo_contrast) + ": must be in (0, 4]");
  }
  if (threads < 0 || threads > 256) {
    return Status(Errc::kInvalid, "terrain.threads = " + std::to_string(threads) + ": must be in [0, 256]");
  }
  return Status::ok();
}

namespace {

using detail::hash;
using detail::unitFloat;

// 16 unit gradients (angles k * 22.5 deg), written out so no libm call is involved.
constexpr float kGrad[16][2] = {
    {1.0f, 0.0f},  {0.9238795f, 0.3826834f},   {0.7071068f, 0.7071068f},   {0.3826834f, 0.9238795f},
    {0.0f, 1.0f},  {-0.3826834f, 0.9238795f},  {-0.7071068f, 0.7071068f},  {-0.9238795f, 0.3826834f},
    {-1.0f, 0.0f}, {-0.9238795f, -0.3826834f}, {-0.7071068f, -0.7071068f}, {-0.3826834f, -0.9238795f},
    {0.0f, -1.0f}, {0.3826834f, -0.9238795f},  {0.7071068f, -0.7071068f},  {0.9238795f, -0.3826834f}};

inline float fade(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }

// Adds amp * gradient noise with lattice spacing 2^k texels to one row of an N-texel tile.
void addGradientOctave(float* row, int y, int n_log2, int k, float amp, std::uint64_t key) {
  const int spacing = 1 << k;
  const int cells = 1 << (n_log2 - k);
  const int mask = cells - 1;
  const int cy0 = y >> k;
  const int cy1 = (cy0 + 1) & mask;
  const float inv = 1.0f / static_cast<float>(spacing);
  const float fy = static_cast<float>(y & (spacing - 1)) * inv;
  const float wy = fade(fy);
  for (int cx0 = 0; cx0 < cells; ++cx0) {
    const int cx1 = (cx0 + 1) & mask;
    const float* g00 = kGrad[hash(key, static_cast<std::uint64_t>(cx0), static_cast<std::uint64_t>(cy0)) & 15];
    const float* g10 = kGrad[hash(key, static_cast<std::uint64_t>(cx1), static_cast<std::uint64_t>(cy0)) & 15];
    const float* g01 = kGrad[hash(key, static_cast<std::uint64_t>(cx0), static_cast<std::uint64_t>(cy1)) & 15];
    const float* g11 = kGrad[hash(key, static_cast<std::uint64_t>(cx1), static_cast<std::uint64_t>(cy1)) & 15];
    float* out = row + cx0 * spacing;
    for (int i = 0; i < spacing; ++i) {
      const float fx = static_cast<float>(i) * inv;
      const float wx = fade(fx);
      const float n00 = g00[0] * fx + g00[1] * fy;
      const float n10 = g10[0] * (fx - 1.0f) + g10[1] * fy;
      const float n01 = g01[0] * fx + g01[1] * (fy - 1.0f);
      const float n11 = g11[0] * (fx - 1.0f) + g11[1] * (fy - 1.0f);
      const float a = n00 + wx * (n10 - n00);
      const float b = n01 + wx * (n11 - n01);
      out[i] += amp * (a + wy * (b - a));
    }
  }
}

template <typename Fn>
void parallelRows(int rows, int threads, Fn&& fn) {
  if (threads <= 1) {
    for (int y = 0; y < rows; ++y) fn(y);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int y = t; y < rows; y += threads) fn(y);
    });
  }
  for (auto& th : pool) th.join();
}

// Salts that separate the independent random streams of one seed.
enum Stream : std::uint64_t {
  kHeightNoise = 1,
  kAlbedoNoise = 2,
  kGrain = 3,
  kCraters = 4,
  kRocks = 5,
};

struct Tile {
  int n_log2 = 0;
  int n = 0;
  std::vector<float> h;  // metres
  std::vector<float> a;  // albedo
  float& H(int x, int y) { return h[static_cast<std::size_t>(y & (n - 1)) * n + (x & (n - 1))]; }
  float& A(int x, int y) { return a[static_cast<std::size_t>(y & (n - 1)) * n + (x & (n - 1))]; }
};

// Crater size classes: radius range (m) and count per 1000 m^2 before crater_density.
struct CraterClass {
  float r_min, r_max, per_1000m2;
};
constexpr CraterClass kCraterClasses[] = {
    {0.25f, 0.5f, 12.0f}, {0.5f, 1.0f, 5.0f}, {1.0f, 2.0f, 2.0f}, {2.0f, 4.5f, 0.6f}};

// Rock size classes: radius range (m) and fraction of the ground they cover.
struct RockClass {
  float r_min, r_max, coverage;
};
constexpr RockClass kRockClasses[] = {{0.015f, 0.03f, 0.03f}, {0.03f, 0.06f, 0.03f}, {0.06f, 0.12f, 0.025f},
                                      {0.12f, 0.25f, 0.02f},  {0.25f, 0.5f, 0.012f}, {0.5f, 1.0f, 0.006f}};

// Log-uniform in [lo, hi) without libm: piecewise-linear in log2 through powers of two is
// close enough for a size distribution and exact across platforms.
float logUniform(float lo, float hi, float u) {
  // hi/lo is at most ~2.25 in every class table above, so a geometric interpolation in two
  // halves (through the geometric mean computed with sqrt) is adequate.
  const float mid = std::sqrt(lo * hi);
  if (u < 0.5f) return lo + (mid - lo) * (2.0f * u);
  return mid + (hi - mid) * (2.0f * u - 1.0f);
}

void splatCraters(Tile& tile, const TerrainConfig& c) {
  const float texel = static_cast<float>(c.texel_m);
  const double area = static_cast<double>(tile.n) * tile.n * c.texel_m * c.texel_m;
  int class_index = 0;
  for (const CraterClass& cc : kCraterClasses) {
    const auto count =
        static_cast<std::int64_t>(static_cast<double>(cc.per_1000m2) * c.crater_density * area / 1000.0 + 0.5);
    for (std::int64_t i = 0; i < count; ++i) {
      const std::uint64_t key =
          hash(c.seed, kCraters, static_cast<std::uint64_t>(class_index), static_cast<std::uint64_t>(i));
      const float cx = unitFloat(hash(key, 0)) * static_cast<float>(tile.n);
      const float cy = unitFloat(hash(key, 1)) * static_cast<float>(tile.n);
      const float r_m = logUniform(cc.r_min, cc.r_max, unitFloat(hash(key, 2)));
      const float depth_m = r_m * (0.16f + 0.12f * unitFloat(hash(key, 3)));
      const float rim_m = depth_m * (0.2f + 0.2f * unitFloat(hash(key, 4)));
      const float albedo_floor = -0.05f * unitFloat(hash(key, 5));
      const float albedo_ejecta = 0.03f + 0.06f * unitFloat(hash(key, 6));
      const float r_tx = r_m / texel;
      const float reach = r_tx * 1.6f;
      const int x0 = static_cast<int>(std::floor(cx - reach)), x1 = static_cast<int>(std::ceil(cx + reach));
      const int y0 = static_cast<int>(std::floor(cy - reach)), y1 = static_cast<int>(std::ceil(cy + reach));
      const float inv_r = 1.0f / r_tx;
      for (int y = y0; y <= y1; ++y) {
        const float dy = (static_cast<float>(y) - cy) * inv_r;
        for (int x = x0; x <= x1; ++x) {
          const float dx = (static_cast<float>(x) - cx) * inv_r;
          const float r2 = dx * dx + dy * dy;
          if (r2 >= 2.56f) continue;
          float dh, da;
          if (r2 < 1.0f) {
            // Parabolic bowl from -depth at the centre up to the rim crest.
            dh = -depth_m + (depth_m + rim_m) * r2;
            da = albedo_floor * (1.0f - r2) + albedo_ejecta * r2 * r2 * r2;
          } else {
            const float r = std::sqrt(r2);
            const float s = 1.0f - (r - 1.0f) / 0.6f;  // 1 at the crest, 0 at 1.6 R
            dh = rim_m * s * s;
            da = albedo_ejecta * s * s * s;
          }
          tile.H(x, y) += dh;
          tile.A(x, y) += da;
        }
      }
    }
    ++class_index;
  }
}

void splatRocks(Tile& tile, std::vector<float>& rock, const TerrainConfig& c, int class_begin, int class_end) {
  const float texel = static_cast<float>(c.texel_m);
  const double area = static_cast<double>(tile.n) * tile.n * c.texel_m * c.texel_m;
  const int n = tile.n;
  for (int class_index = class_begin; class_index < class_end; ++class_index) {
    const RockClass& rc = kRockClasses[class_index];
    if (c.max_rock_radius_m > 0.0 && static_cast<double>(rc.r_max) > c.max_rock_radius_m) continue;
    const double r_mean = 0.5 * static_cast<double>(rc.r_min + rc.r_max);
    const auto count = static_cast<std::int64_t>(
        static_cast<double>(rc.coverage) * c.rock_density * area / (3.14159265358979 * r_mean * r_mean) + 0.5);
    for (std::int64_t i = 0; i < count; ++i) {
      const std::uint64_t key =
          hash(c.seed, kRocks, static_cast<std::uint64_t>(class_index), static_cast<std::uint64_t>(i));
      const float cx = unitFloat(hash(key, 0)) * static_cast<float>(n);
      const float cy = unitFloat(hash(key, 1)) * static_cast<float>(n);
      const float r_m = logUniform(rc.r_min, rc.r_max, unitFloat(hash(key, 2)));
      const float height_m = r_m * (0.3f + 0.3f * unitFloat(hash(key, 3)));
      const float elong = 0.7f + 0.3f * unitFloat(hash(key, 4));
      // Orientation: a random vector normalised (rejection-free; the zero vector is avoided
      // by the offset).
      float ox = unitFloat(hash(key, 5)) - 0.5f, oy = unitFloat(hash(key, 6)) - 0.5f + 1e-3f;
      const float on = std::sqrt(ox * ox + oy * oy);
      ox /= on;
      oy /= on;
      // Basalt (dark) to bright weathered rinds; rocks read against the soil both ways.
      const float u = unitFloat(hash(key, 7));
      const float albedo = u < 0.65f ? 0.22f + 0.15f * u : 0.5f + 0.4f * (u - 0.65f);
      const float r_tx = r_m / texel;
      const int x0 = static_cast<int>(std::floor(cx - r_tx)), x1 = static_cast<int>(std::ceil(cx + r_tx));
      const int y0 = static_cast<int>(std::floor(cy - r_tx)), y1 = static_cast<int>(std::ceil(cy + r_tx));
      const float inv_a = 1.0f / r_tx, inv_b = 1.0f / (r_tx * elong);
      for (int y = y0; y <= y1; ++y) {
        const float dy = static_cast<float>(y) - cy;
        for (int x = x0; x <= x1; ++x) {
          const float dx = static_cast<float>(x) - cx;
          const float pa = (dx * ox + dy * oy) * inv_a;
          const float pb = (-dx * oy + dy * ox) * inv_b;
          const float q2 = pa * pa + pb * pb;
          if (q2 >= 1.0f) continue;
          const float w = 1.0f - q2;
          const float profile = height_m * w * w;
          float& cur = rock[static_cast<std::size_t>(y & (n - 1)) * n + (x & (n - 1))];
          if (profile <= cur) continue;
          cur = profile;
          // Keep the soil's fine texture on the rock, around the rock's own albedo; blend at
          // the edge so the outline is not a one-texel step.
          float& a = tile.A(x, y);
          const float rock_a = albedo + 0.8f * (a - 0.42f);
          const float blend = std::min(1.0f, w * 4.0f);
          a += blend * (rock_a - a);
        }
      }
    }
  }
}

// Blocks of 2^k geometry cells per side for the fine ceilings (8 cm at the default 2 cm).
constexpr int kFineBlockLog2 = 2;

// Highest sample of each block of 2^block_log2 cells, including the far edge samples its
// border cells use (the bilinear surface never exceeds its corner samples).
std::vector<float> blockMaxima(const std::vector<float>& height, int hs, int block_log2) {
  const int cells = 1 << block_log2, blocks = hs >> block_log2, mask = hs - 1;
  std::vector<float> out(static_cast<std::size_t>(blocks) * blocks, 0.0f);
  for (int by = 0; by < blocks; ++by) {
    for (int bx = 0; bx < blocks; ++bx) {
      float m = -1e30f;
      for (int y = by * cells; y <= (by + 1) * cells; ++y) {
        const float* row = height.data() + static_cast<std::size_t>(y & mask) * hs;
        for (int x = bx * cells; x <= (bx + 1) * cells; ++x) m = std::max(m, row[x & mask]);
      }
      out[static_cast<std::size_t>(by) * blocks + bx] = m;
    }
  }
  return out;
}

// Max over each block's 3x3 neighbourhood (periodic), so a value holds within one block
// sideways of any point of its block.
std::vector<float> dilatedMax3x3(const std::vector<float>& v, int n) {
  std::vector<float> out(v.size(), 0.0f);
  const int mask = n - 1;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      float m = -1e30f;
      for (int oy = -1; oy <= 1; ++oy) {
        for (int ox = -1; ox <= 1; ++ox) {
          m = std::max(m, v[static_cast<std::size_t>((y + oy) & mask) * n + ((x + ox) & mask)]);
        }
      }
      out[static_cast<std::size_t>(y) * n + x] = m;
    }
  }
  return out;
}

// The tile's relief, albedo and grain noise, then its craters.
Tile noiseTile(const TerrainConfig& c, int threads) {
  Tile tile;
  tile.n_log2 = c.size_log2;
  tile.n = 1 << c.size_log2;
  const int n = tile.n;
  const std::size_t count = static_cast<std::size_t>(n) * n;
  tile.h.assign(count, 0.0f);
  tile.a.assign(count, 0.42f);

  // Octave lattice spacings are powers of two in texels; find the one nearest a length.
  const auto octaveFor = [&](double length_m) {
    int k = 1;
    while (k < c.size_log2 - 1 && static_cast<double>(1 << (k + 1)) * c.texel_m <= length_m) ++k;
    return k;
  };
  const int h_top = c.size_log2 - 1;  // half the tile
  const int h_bottom = std::min(h_top, octaveFor(0.16));
  const int a_top = std::min(h_top, octaveFor(5.0));

  parallelRows(n, threads, [&](int y) {
    float* hrow = tile.h.data() + static_cast<std::size_t>(y) * n;
    float* arow = tile.a.data() + static_cast<std::size_t>(y) * n;
    // Relief: persistence 0.45 keeps slopes moderate while the large octaves give metres.
    float amp = static_cast<float>(c.relief_m);
    for (int k = h_top; k >= h_bottom; --k) {
      addGradientOctave(hrow, y, c.size_log2, k, amp, hash(c.seed, kHeightNoise, static_cast<std::uint64_t>(k)));
      amp *= 0.45f;
    }
    // Albedo: dust/soil patches at metres, then progressively finer mottling down to 2 cm.
    for (int k = a_top; k >= 1; --k) {
      const float ak = k >= a_top - 2 ? 0.10f : (k >= 3 ? 0.055f : 0.045f);
      addGradientOctave(arow, y, c.size_log2, k, ak, hash(c.seed, kAlbedoNoise, static_cast<std::uint64_t>(k)));
    }
    // Grain: white per texel (the mip chain filters it when it is smaller than a pixel).
    for (int x = 0; x < n; ++x) {
      arow[x] += 0.07f *
                 (unitFloat(hash(c.seed, kGrain, static_cast<std::uint64_t>(y), static_cast<std::uint64_t>(x))) - 0.5f);
    }
  });

  splatCraters(tile, c);
  return tile;
}

std::vector<std::uint8_t> shadeTexels(Tile& tile, const TerrainConfig& c, int threads) {
  // Shading with a fixed sun (elevation 35 deg, azimuth 30 deg), normalised so flat ground is
  // at its albedo; ambient sky light keeps slopes facing away from the sun textured.
  constexpr float kSun[3] = {0.7094064f, 0.4095760f, 0.5735764f};
  constexpr float kAmbient = 0.25f;
  constexpr float kScale = 255.0f * 0.85f;
  const int n = tile.n;
  std::vector<std::uint8_t> texels(tile.h.size(), 0);
  const float inv_2texel = static_cast<float>(0.5 / c.texel_m);
  const auto contrast = static_cast<float>(c.albedo_contrast);
  constexpr float kMeanAlbedo = 0.42f;  // noiseTile's base
  parallelRows(n, threads, [&](int y) {
    std::uint8_t* out = texels.data() + static_cast<std::size_t>(y) * n;
    for (int x = 0; x < n; ++x) {
      const float hx = (tile.H(x + 1, y) - tile.H(x - 1, y)) * inv_2texel;
      const float hy = (tile.H(x, y + 1) - tile.H(x, y - 1)) * inv_2texel;
      const float inv_len = 1.0f / std::sqrt(hx * hx + hy * hy + 1.0f);
      const float lambert = std::max(0.0f, (-hx * kSun[0] - hy * kSun[1] + kSun[2]) * inv_len);
      const float shade = kAmbient + (1.0f - kAmbient) * lambert / kSun[2];
      const float a = contrast == 1.0f ? tile.A(x, y) : kMeanAlbedo + contrast * (tile.A(x, y) - kMeanAlbedo);
      const float v = kScale * a * shade;
      out[x] = static_cast<std::uint8_t>(std::min(255.0f, std::max(0.0f, v) + 0.5f));
    }
  });
  return texels;
}

// One mip level down: each texel the rounded mean of a 2x2 block of `src` (size x size).
std::vector<std::uint8_t> halveTexels(const std::vector<std::uint8_t>& src_texels, int src_size) {
  const int size = src_size / 2;
  std::vector<std::uint8_t> texels(static_cast<std::size_t>(size) * size);
  for (int y = 0; y < size; ++y) {
    const std::uint8_t* r0 = src_texels.data() + static_cast<std::size_t>(2 * y) * src_size;
    const std::uint8_t* r1 = r0 + src_size;
    std::uint8_t* o = texels.data() + static_cast<std::size_t>(y) * size;
    for (int x = 0; x < size; ++x) {
      o[x] = static_cast<std::uint8_t>((r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1] + 2) >> 2);
    }
  }
  return texels;
}

// Per tile of the height field (hs x hs cells, periodic): the steepest slope and the highest
// point over the 3x3 neighbouring tiles. Returns the steepest slope anywhere.
float slopeBounds(const std::vector<float>& height, int hs, int tile_cells_log2, double inv_hcell,
                  std::vector<detail::TileBound>* bounds) {
  const int hmask = hs - 1;
  const int tiles = hs / (1 << tile_cells_log2);
  const int tile_mask = tiles - 1;
  std::vector<float> tdx(static_cast<std::size_t>(tiles) * tiles, 0.0f), tdy(tdx.size(), 0.0f);
  for (int y = 0; y < hs; ++y) {
    for (int x = 0; x < hs; ++x) {
      const float v = height[static_cast<std::size_t>(y) * hs + x];
      const float dx = std::abs(height[static_cast<std::size_t>(y) * hs + ((x + 1) & hmask)] - v);
      const float dy = std::abs(height[static_cast<std::size_t>((y + 1) & hmask) * hs + x] - v);
      // A cell [x, x+1] x [y, y+1] uses the x-edges at rows y and y+1 and the y-edges at
      // columns x and x+1; charge each edge to every tile whose cells use it.
      const std::size_t ti = static_cast<std::size_t>(y >> tile_cells_log2) * tiles + (x >> tile_cells_log2);
      const std::size_t ti_up =
          static_cast<std::size_t>(((y - 1) & hmask) >> tile_cells_log2) * tiles + (x >> tile_cells_log2);
      const std::size_t ti_left =
          static_cast<std::size_t>(y >> tile_cells_log2) * tiles + (((x - 1) & hmask) >> tile_cells_log2);
      tdx[ti] = std::max(tdx[ti], dx);
      tdx[ti_up] = std::max(tdx[ti_up], dx);
      tdy[ti] = std::max(tdy[ti], dy);
      tdy[ti_left] = std::max(tdy[ti_left], dy);
    }
  }
  std::vector<float> slope(tdx.size());
  float global = 0.0f;
  for (std::size_t i = 0; i < slope.size(); ++i) {
    slope[i] = std::sqrt(tdx[i] * tdx[i] + tdy[i] * tdy[i]) * static_cast<float>(inv_hcell);
    global = std::max(global, slope[i]);
  }
  const std::vector<float> top = blockMaxima(height, hs, tile_cells_log2);
  bounds->assign(slope.size(), detail::TileBound{0.0f, 0.0f});
  for (int ty = 0; ty < tiles; ++ty) {
    for (int tx = 0; tx < tiles; ++tx) {
      float m = 0.0f, c_max = -1e30f;
      for (int oy = -1; oy <= 1; ++oy) {
        for (int ox = -1; ox <= 1; ++ox) {
          const std::size_t i = static_cast<std::size_t>((ty + oy) & tile_mask) * tiles + ((tx + ox) & tile_mask);
          m = std::max(m, slope[i]);
          c_max = std::max(c_max, top[i]);
        }
      }
      // A hair of margin for the float rounding of the bounds themselves.
      (*bounds)[static_cast<std::size_t>(ty) * tiles + tx] = detail::TileBound{m * 1.0001f + 1e-6f, c_max + 1e-4f};
    }
  }
  return global;
}

}  // namespace

Terrain::Terrain(const TerrainConfig& config) : config_(config) {}
Terrain::~Terrain() = default;

Result<std::unique_ptr<Terrain>> Terrain::generate(const TerrainConfig& config) {
  if (Status s = config.validate(); !s) return s;
  std::unique_ptr<Terrain> t(new Terrain(config));
  const TerrainConfig& c = t->config_;
  const int threads = c.threads > 0 ? c.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  Tile tile = noiseTile(c, threads);
  const int n = tile.n;
  const std::size_t count = tile.h.size();
  // Geometry gets the rocks from 6 cm radius up; the pebbles below that are a few mm tall,
  // so they only shade (like a normal map). Left in the geometry they would set the slope
  // bound of every tile and slow every ray for no visible depth.
  const int step = 1 << c.height_step_log2;
  t->hsize_ = n / step;
  t->hmask_ = t->hsize_ - 1;
  t->hcell_m_ = c.texel_m * step;
  t->inv_hcell_ = 1.0 / t->hcell_m_;
  t->height_.resize(static_cast<std::size_t>(t->hsize_) * t->hsize_);
  float hmin = 0.0f, hmax = 0.0f;
  {
    constexpr int kFirstGeometryRockClass = 2;
    constexpr int kRockClassCount = static_cast<int>(sizeof(kRockClasses) / sizeof(kRockClasses[0]));
    std::vector<float> rock(count, 0.0f);
    splatRocks(tile, rock, c, kFirstGeometryRockClass, kRockClassCount);
    hmin = c.flat ? 0.0f : tile.h[0] + rock[0];
    hmax = hmin;
    for (int y = 0; y < t->hsize_; ++y) {
      for (int x = 0; x < t->hsize_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y * step) * n + static_cast<std::size_t>(x * step);
        const float v = c.flat ? 0.0f : tile.h[i] + rock[i];
        t->height_[static_cast<std::size_t>(y) * t->hsize_ + x] = v;
        hmin = std::min(hmin, v);
        hmax = std::max(hmax, v);
      }
    }
    splatRocks(tile, rock, c, 0, kFirstGeometryRockClass);
    for (std::size_t i = 0; i < count; ++i) tile.h[i] += rock[i];
  }

  Mip level0;
  level0.size = n;
  level0.texels = shadeTexels(tile, c, threads);
  t->mips_.push_back(std::move(level0));
  while (t->mips_.back().size > 8) {
    const Mip& src = t->mips_.back();
    Mip dst;
    dst.size = src.size / 2;
    dst.texels = halveTexels(src.texels, src.size);
    t->mips_.push_back(std::move(dst));
  }

  // Inside a bilinear cell each gradient component is a blend of that direction's edge
  // differences, so sqrt(max_dx^2 + max_dy^2) / cell bounds |grad h| in the cell. Taken per
  // tile of 32 cells, then dilated over the 3x3 neighbouring tiles.
  const int hs = t->hsize_;
  const int tile_cells_log2 = std::min(5, c.size_log2 - c.height_step_log2 - 2);
  const int tile_cells = 1 << tile_cells_log2;
  t->tiles_ = hs / tile_cells;
  t->tile_cells_log2_ = tile_cells_log2;
  t->tile_mask_ = t->tiles_ - 1;
  t->tile_m_ = t->hcell_m_ * tile_cells;
  t->inv_tile_m_ = 1.0 / t->tile_m_;
  const float global = slopeBounds(t->height_, hs, tile_cells_log2, t->inv_hcell_, &t->tile_bound_);
  // Finer ceilings for the last fall before the height lookups start.
  const int fine_log2 = std::min(kFineBlockLog2, tile_cells_log2);
  t->fine_per_side_ = hs >> fine_log2;
  t->fine_log2_ = fine_log2;
  t->fine_ceiling_ = dilatedMax3x3(blockMaxima(t->height_, hs, fine_log2), t->fine_per_side_);
  for (float& v : t->fine_ceiling_) v += 1e-4f;
  t->max_slope_ = static_cast<double>(global) * 1.0001 + 1e-6;
  t->min_h_ = hmin;
  t->max_h_ = hmax;
  t->period_m_ = n * c.texel_m;
  t->inv_texel_ = 1.0 / c.texel_m;
  return t;
}

}  // namespace flyvo::synth
