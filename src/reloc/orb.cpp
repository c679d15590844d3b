#include "flyvo/reloc/orb.h"

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <numbers>
#include <string>

#include "flyvo/vision/fast.h"
#include "flyvo/vision/kernels.h"
#include "splitmix64.h"

namespace flyvo::reloc {
namespace {

// The descriptor patch is 31 px; corners closer than kEdgeThreshold to a level's border are
// dropped, which leaves room for the steered pattern (kPatternReach), the smoothing around it
// and the orientation disc.
constexpr int kPatchSize = 31;
constexpr int kHalfPatch = kPatchSize / 2;
constexpr int kEdgeThreshold = kPatchSize;
// The pattern's points are uniform over the 31 x 31 patch (BRIEF's G I): spread tests are less
// correlated than Gaussian ones (G II) crowding the centre, which once steered mostly measure
// the same central gradient; on the revisit flight's kidnaps G II let ~10x more wrong
// candidates through the putative matching. Rotated, a point reaches 15 sqrt 2 < 22 px out.
constexpr int kPatternReach = 22;
constexpr int kPairs = 256;
constexpr int kAngleBins = 30;  // 12 degrees each
// Smoothing: [1 2 3 4 5 4 3 2 1] along rows and columns (two 5-box passes each way, sigma 2 as
// ORB's Gaussian), so a sample reads 4 px around it.
constexpr int kSmoothRadius = 4;
constexpr int kDiscSpan = 2 * kHalfPatch + 2;  // the orientation disc's rows, padded to 32
static_assert(kPatternReach + kSmoothRadius < kEdgeThreshold, "the steered pattern's samples must be smoothed pixels");

using detail::SplitMix64;  // the pattern is the same bits everywhere

struct Point {
  int x = 0;
  int y = 0;
  bool operator==(const Point&) const = default;
};

// The 256 test pairs, fixed seed; no two pairs alike and no pair of one point twice.
std::array<std::array<Point, 2>, kPairs> makePattern() {
  SplitMix64 rng{0x666C79766F4F5242ull};  // "flyvoORB"
  std::array<std::array<Point, 2>, kPairs> pairs{};
  const auto draw = [&rng] {
    const auto x = static_cast<int>(rng.below(kPatchSize)) - kHalfPatch;
    const auto y = static_cast<int>(rng.below(kPatchSize)) - kHalfPatch;
    return Point{x, y};
  };
  int n = 0;
  while (n < kPairs) {
    const std::array<Point, 2> pair{draw(), draw()};
    if (pair[0] == pair[1]) continue;
    bool seen = false;
    for (int i = 0; i < n && !seen; ++i) {
      const auto& q = pairs[static_cast<std::size_t>(i)];
      seen = (q[0] == pair[0] && q[1] == pair[1]) || (q[0] == pair[1] && q[1] == pair[0]);
    }
    if (!seen) pairs[static_cast<std::size_t>(n++)] = pair;
  }
  return pairs;
}

struct Detection {
  std::int64_t score = 0;  // 25 x Harris response (k = 0.04), exact
  std::int16_t x = 0;      // level pixels
  std::int16_t y = 0;
  std::int16_t level = 0;
};

// Strongest first; a total order, so the selection never depends on the sort's whims.
bool stronger(const Detection& a, const Detection& b) {
  if (a.score != b.score) return a.score > b.score;
  if (a.level != b.level) return a.level < b.level;
  if (a.y != b.y) return a.y < b.y;
  return a.x < b.x;
}

// Bresenham circle of radius 3 (the FAST ring).
constexpr int kRingX[16] = {0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1};
constexpr int kRingY[16] = {-3, -3, -2, -1, 0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3};

// FAST's score (Rosten et al.): the largest threshold at which (x, y) is still a FAST-9 corner,
// i.e. over the 16 arcs of 9 contiguous ring pixels the best smallest difference from the
// centre, on either side, minus one. So score >= t exactly when vision::isFast9Corner(t) holds.
// Fixed-length 16-bit loops.
// `ring` holds the ring's offsets in the image.
int fastScore(const std::uint8_t* c, const std::array<std::ptrdiff_t, 16>& ring) {
  std::int16_t d[24];
  for (int i = 0; i < 16; ++i) d[i] = static_cast<std::int16_t>(c[ring[static_cast<std::size_t>(i)]] - c[0]);
  for (int i = 0; i < 8; ++i) d[16 + i] = d[i];
  // Minima and maxima of runs of 2, 4, 8 and then 9 ring pixels.
  std::int16_t lo2[23], hi2[23], lo4[21], hi4[21];
  for (int i = 0; i < 23; ++i) {
    lo2[i] = std::min(d[i], d[i + 1]);
    hi2[i] = std::max(d[i], d[i + 1]);
  }
  for (int i = 0; i < 21; ++i) {
    lo4[i] = std::min(lo2[i], lo2[i + 2]);
    hi4[i] = std::max(hi2[i], hi2[i + 2]);
  }
  std::int16_t bright = -256;
  std::int16_t dark = 256;
  for (int k = 0; k < 16; ++k) {
    bright = std::max(bright, std::min(std::min(lo4[k], lo4[k + 4]), d[k + 8]));
    dark = std::min(dark, std::max(std::max(hi4[k], hi4[k + 4]), d[k + 8]));
  }
  return std::max<int>(bright, -dark) - 1;
}

// 25 x the Harris response det - 0.04 trace^2 of the 8x8 structure tensor around (x, y), in
// exact integers (the sums are exact and so is their combination: no rounding to differ
// between platforms).
std::int64_t harrisScore25(const ImageView8& img, int x, int y) {
  const vision::GradientSums8 g = vision::gradientSums8x8(img.data + (y - 4) * img.stride + (x - 4), img.stride);
  const std::int64_t a = g.xx;
  const std::int64_t b = g.xy;
  const std::int64_t c = g.yy;
  return 25 * (a * c - b * b) - (a + c) * (a + c);
}

// Two 5-box passes along a row: out[x] = sum_{d=-4..4} (5 - |d|) in[x + d] for x in
// [kSmoothRadius, w - kSmoothRadius). tmp has w entries.
template <typename In>
void smoothRow9(const In* in, std::uint16_t* tmp, std::uint16_t* out, int w) {
  for (int x = 2; x < w - 2; ++x)
    tmp[x] = static_cast<std::uint16_t>(in[x - 2] + in[x - 1] + in[x] + in[x + 1] + in[x + 2]);
  for (int x = 4; x < w - 4; ++x)
    out[x] = static_cast<std::uint16_t>(tmp[x - 2] + tmp[x - 1] + tmp[x] + tmp[x + 1] + tmp[x + 2]);
}

// out[x] = (sum of rows 0..4 from `first` at x) >> shift, x in [kSmoothRadius, w -
// kSmoothRadius). The callers' sums fit 16 bits, and saying so lets the loop run in 16-bit lanes.
// (The shift is a template argument: a constant shift vectorises, a variable one did not.)
template <int kShift>
void sumRows5(const std::uint16_t* first, std::ptrdiff_t stride, std::uint16_t* out, int w) {
  const std::uint16_t* r0 = first;
  const std::uint16_t* r1 = r0 + stride;
  const std::uint16_t* r2 = r1 + stride;
  const std::uint16_t* r3 = r2 + stride;
  const std::uint16_t* r4 = r3 + stride;
  for (int x = kSmoothRadius; x < w - kSmoothRadius; ++x)
    out[x] = static_cast<std::uint16_t>(static_cast<std::uint16_t>(r0[x] + r1[x] + r2[x] + r3[x] + r4[x]) >> kShift);
}

}  // namespace

Status OrbExtractorConfig::validate() const {
  if (max_features < 1 || max_features > 100000)
    return {Errc::kInvalid, "orb.max_features = " + std::to_string(max_features) + ": must be 1..100000"};
  if (levels < 1 || levels > 16)
    return {Errc::kInvalid, "orb.levels = " + std::to_string(levels) + ": must be 1..16"};
  if (!(scale_factor > 1.0f) || scale_factor > 2.0f)
    return {Errc::kInvalid, "orb.scale_factor = " + std::to_string(scale_factor) + ": must be in (1, 2]"};
  if (fast_threshold < 1 || fast_threshold > 255)
    return {Errc::kInvalid, "orb.fast_threshold = " + std::to_string(fast_threshold) + ": must be 1..255"};
  if (extra_min_level < 0 || extra_min_level >= levels)
    return {Errc::kInvalid, "orb.extra_min_level = " + std::to_string(extra_min_level) + ": must be 0..levels - 1"};
  if (!(min_distance_px >= 0.0f) || min_distance_px > 64.0f)
    return {Errc::kInvalid, "orb.min_distance_px must be in [0, 64]"};
  if (width <= 2 * kEdgeThreshold || height <= 2 * kEdgeThreshold || width > 16384 || height > 16384)
    return {Errc::kInvalid, "orb image size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": must exceed " + std::to_string(2 * kEdgeThreshold) +
                                " px each way (and be at most 16384)"};
  return Status::ok();
}

struct OrbExtractor::Impl {
  struct Level {
    int width = 0;
    int height = 0;
    // Level-0 pixels per pixel of this level; a level pixel x is at (x + 0.5) scale - 0.5
    // at level 0 (pixel centres, as the resampling below). A float, so the product with a
    // pixel index is exact in double and nothing depends on whether the compiler fuses it.
    float scale = 1.0f;
    Image8 image;    // levels >= 1 (level 0 is the caller's image)
    int budget = 0;  // extra corners kept from this level
    // Bilinear resampling from the level below (scale_factor != 2): per column, the left
    // source pixel and the right one's weight in 1/1024; per row the same.
    std::vector<std::int32_t> x0, y0;
    std::vector<std::uint16_t> wx, wy;
  };
  std::vector<Level> levels;
  bool half_sample = false;
  // The coarsest level large enough to hold a corner clear of kEdgeThreshold; coarser ones
  // are neither built nor searched.
  int top_level = 0;

  // Steered pattern: per angle bin, the offsets of the 2 x 256 points into the smoothed
  // buffer (row stride smooth_stride).
  std::vector<std::int32_t> steered;
  // Orientation-bin boundaries: the unit vector at 12k degrees, times 2^15.
  std::array<std::int64_t, kAngleBins + 1> bin_cos{}, bin_sin{};
  // Per disc row |dy|, over the span dx = -15..16: dx inside the disc, else 0; and 1 inside.
  std::array<std::array<std::int16_t, kDiscSpan>, kHalfPatch + 1> disc_x{}, disc_in{};

  // Smoothing: one level at a time, in two level-0-sized buffers (rows of the pass along x,
  // then the result) and one for the first column pass.
  int smooth_stride = 0;
  std::vector<std::uint16_t> smooth_a, smooth_b, smooth_row;
  std::vector<std::uint32_t> blend;  // the resampling's row blend, level-0 wide

  // FAST with non-max suppression over three rows of scores (0 = no corner).
  std::vector<std::int32_t> pretest;
  std::array<std::vector<std::int32_t>, 3> ring_score;
  std::array<std::vector<std::int32_t>, 3> ring_xs;
  std::array<int, 3> ring_n{};
  std::vector<Detection> level_dets;  // one level's survivors, compacted to its budget when full
  std::vector<Detection> detected;    // all levels' kept corners
  // Per output feature, its pixel at its own level.
  std::vector<std::array<std::int16_t, 2>> feature_px;

  // Given-corner lookup for the duplicate test: a grid of min_distance_px cells.
  int grid_cell = 1, grid_cols = 0, grid_rows = 0;
  std::vector<std::int32_t> grid_head;
  std::vector<std::int32_t> grid_next;

  ImageView8 levelView(const ImageView8& base, int l) const {
    return l == 0 ? base : levels[static_cast<std::size_t>(l)].image.view();
  }
  void buildPyramid(const ImageView8& base, int top_level);
  void detectLevel(const ImageView8& img, int level, int threshold);
  void keepBest(std::size_t budget);
  void smoothLevel(const ImageView8& img, int y_begin, int y_end);
  int angleBin(const ImageView8& img, int x, int y) const;
  OrbDescriptor describe(int x, int y, int bin) const;
};

OrbExtractor::OrbExtractor(const OrbExtractorConfig& config) : config_(config), impl_(std::make_unique<Impl>()) {}
OrbExtractor::~OrbExtractor() = default;

Result<std::unique_ptr<OrbExtractor>> OrbExtractor::create(const OrbExtractorConfig& config) {
  if (Status s = config.validate(); !s) return s;
  std::unique_ptr<OrbExtractor> e(new OrbExtractor(config));
  Impl& im = *e->impl_;
  const int n_levels = config.levels;
  im.levels.resize(static_cast<std::size_t>(n_levels));
  im.half_sample = config.scale_factor == 2.0f;
  double scale = 1.0;
  for (int l = 0; l < n_levels; ++l) {
    Impl::Level& lv = im.levels[static_cast<std::size_t>(l)];
    if (l == 0) {
      lv.width = config.width;
      lv.height = config.height;
    } else {
      const Impl::Level& below = im.levels[static_cast<std::size_t>(l - 1)];
      scale *= static_cast<double>(config.scale_factor);
      if (im.half_sample) {
        lv.width = below.width / 2;
        lv.height = below.height / 2;
      } else {
        lv.width = std::max(1, static_cast<int>(std::lround(config.width / scale)));
        lv.height = std::max(1, static_cast<int>(std::lround(config.height / scale)));
      }
      lv.image.resize(lv.width, lv.height);
      if (!im.half_sample) {
        // Pixel centres: level pixel i sits at (i + 0.5) f - 0.5 of the level below.
        const double f = static_cast<double>(config.scale_factor);
        const auto table = [f](int n, int src_n, std::vector<std::int32_t>* i0, std::vector<std::uint16_t>* w) {
          i0->resize(static_cast<std::size_t>(n));
          w->resize(static_cast<std::size_t>(n));
          for (int i = 0; i < n; ++i) {
            const double s = std::clamp((i + 0.5) * f - 0.5, 0.0, static_cast<double>(src_n - 1));
            int k = std::min(static_cast<int>(std::floor(s)), src_n - 2);
            const long frac = std::lround((s - k) * 1024.0);
            (*i0)[static_cast<std::size_t>(i)] = k;
            (*w)[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(std::clamp(frac, 0L, 1024L));
          }
        };
        table(lv.width, below.width, &lv.x0, &lv.wx);
        table(lv.height, below.height, &lv.y0, &lv.wy);
      }
    }
    lv.scale = static_cast<float>(scale);
    if (lv.width > 2 * kEdgeThreshold && lv.height > 2 * kEdgeThreshold) im.top_level = l;
  }
  // Per-level budgets as ORB's: geometric in 1 / scale_factor over the detection levels, the
  // rest to the last one.
  const int first = config.extra_min_level;
  const double factor = 1.0 / static_cast<double>(config.scale_factor);
  double norm = 0.0, g = 1.0;
  for (int l = first; l < n_levels; ++l, g *= factor) norm += g;
  int assigned = 0;
  g = 1.0;
  for (int l = first; l < n_levels; ++l, g *= factor) {
    Impl::Level& lv = im.levels[static_cast<std::size_t>(l)];
    lv.budget = l + 1 == n_levels ? std::max(0, config.max_features - assigned)
                                  : static_cast<int>(std::lround(config.max_features * g / norm));
    assigned += lv.budget;
  }

  // The steered pattern for each bin, rotated by the bin's centre angle.
  im.smooth_stride = config.width;
  const auto pattern = makePattern();
  im.steered.resize(static_cast<std::size_t>(kAngleBins) * 2 * kPairs);
  for (int b = 0; b < kAngleBins; ++b) {
    const double a = (b + 0.5) * (2.0 * std::numbers::pi / kAngleBins);
    const double ca = std::cos(a), sa = std::sin(a);
    for (int i = 0; i < kPairs; ++i) {
      for (int j = 0; j < 2; ++j) {
        const Point& p = pattern[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
        const auto rx = static_cast<int>(std::lround(p.x * ca - p.y * sa));
        const auto ry = static_cast<int>(std::lround(p.x * sa + p.y * ca));
        im.steered[static_cast<std::size_t>((b * kPairs + i) * 2 + j)] = ry * im.smooth_stride + rx;
      }
    }
  }
  for (int k = 0; k <= kAngleBins; ++k) {
    const double a = k * (2.0 * std::numbers::pi / kAngleBins);
    im.bin_cos[static_cast<std::size_t>(k)] = std::lround(std::cos(a) * 32768.0);
    im.bin_sin[static_cast<std::size_t>(k)] = std::lround(std::sin(a) * 32768.0);
  }
  for (int dy = 0; dy <= kHalfPatch; ++dy) {
    const int half_width = static_cast<int>(std::sqrt(static_cast<double>(kHalfPatch * kHalfPatch - dy * dy)));
    for (int k = 0; k < kDiscSpan; ++k) {
      const int dx = k - kHalfPatch;
      const bool inside = std::abs(dx) <= half_width;
      im.disc_x[static_cast<std::size_t>(dy)][static_cast<std::size_t>(k)] = static_cast<std::int16_t>(inside ? dx : 0);
      im.disc_in[static_cast<std::size_t>(dy)][static_cast<std::size_t>(k)] = static_cast<std::int16_t>(inside ? 1 : 0);
    }
  }

  const auto level0 = static_cast<std::size_t>(config.width) * static_cast<std::size_t>(config.height);
  im.smooth_a.assign(level0, 0);
  im.smooth_b.assign(level0, 0);
  im.smooth_row.assign(static_cast<std::size_t>(config.width), 0);
  im.blend.assign(static_cast<std::size_t>(config.width), 0);
  im.pretest.assign(static_cast<std::size_t>(config.width), 0);
  for (int r = 0; r < 3; ++r) {
    im.ring_score[static_cast<std::size_t>(r)].assign(static_cast<std::size_t>(config.width), 0);
    im.ring_xs[static_cast<std::size_t>(r)].assign(static_cast<std::size_t>(config.width), 0);
  }
  int max_budget = 0;
  for (const Impl::Level& lv : im.levels) max_budget = std::max(max_budget, lv.budget);
  im.level_dets.reserve(static_cast<std::size_t>(4 * max_budget + 64));
  im.detected.reserve(static_cast<std::size_t>(config.max_features));
  im.feature_px.reserve(static_cast<std::size_t>(config.max_features));
  im.grid_cell = std::max(1, static_cast<int>(std::ceil(config.min_distance_px)));
  im.grid_cols = config.width / im.grid_cell + 1;
  im.grid_rows = config.height / im.grid_cell + 1;
  im.grid_head.assign(static_cast<std::size_t>(im.grid_cols) * static_cast<std::size_t>(im.grid_rows), -1);
  im.grid_next.assign(static_cast<std::size_t>(config.max_features), -1);
  return e;
}

void OrbExtractor::Impl::buildPyramid(const ImageView8& base, int top) {
  for (int l = 1; l <= top; ++l) {
    Level& lv = levels[static_cast<std::size_t>(l)];
    const ImageView8 src = levelView(base, l - 1);
    const MutableImageView8 dst = lv.image.view();
    if (half_sample) {
      vision::halfSample(src.data, src.stride, dst.data, dst.stride, dst.width, dst.height);
      continue;
    }
    // Separable fixed-point bilinear: the two source rows blended per column (contiguous, so
    // it vectorises), then each output pixel from two blended values; exact integers.
    std::uint32_t* bl = blend.data();
    for (int y = 0; y < dst.height; ++y) {
      const std::uint8_t* r0 = src.row(lv.y0[static_cast<std::size_t>(y)]);
      const std::uint8_t* r1 = r0 + src.stride;
      const std::uint32_t w1 = lv.wy[static_cast<std::size_t>(y)];
      const std::uint32_t w0 = 1024 - w1;
      for (int x = 0; x < src.width; ++x) bl[x] = r0[x] * w0 + r1[x] * w1;
      std::uint8_t* out = dst.row(y);
      for (int x = 0; x < dst.width; ++x) {
        const std::int32_t k = lv.x0[static_cast<std::size_t>(x)];
        const std::uint32_t v1 = lv.wx[static_cast<std::size_t>(x)];
        out[x] = static_cast<std::uint8_t>((bl[k] * (1024 - v1) + bl[k + 1] * v1 + (1u << 19)) >> 20);
      }
    }
  }
}

void OrbExtractor::Impl::keepBest(std::size_t budget) {
  if (level_dets.size() <= budget) return;
  std::nth_element(level_dets.begin(), level_dets.begin() + static_cast<std::ptrdiff_t>(budget), level_dets.end(),
                   stronger);
  level_dets.resize(budget);
}

void OrbExtractor::Impl::detectLevel(const ImageView8& img, int level, int threshold) {
  level_dets.clear();
  const auto budget = static_cast<std::size_t>(levels[static_cast<std::size_t>(level)].budget);
  const int b = kEdgeThreshold;
  if (budget == 0 || img.width <= 2 * b || img.height <= 2 * b) return;
  const int n = img.width - 2 * b;
  std::array<std::ptrdiff_t, 16> ring{};
  for (std::size_t i = 0; i < ring.size(); ++i) ring[i] = kRingY[i] * img.stride + kRingX[i];
  // Row y's FAST scores live in ring slot y % 3 (zero where no corner, and all zero between
  // calls); row y - 1 is suppressed once row y is known. Ties go to the later pixel in
  // raster order, so exactly one of two equal neighbours survives.
  for (int y = b; y <= img.height - b; ++y) {
    const auto s = static_cast<std::size_t>(y % 3);
    std::int32_t* score = ring_score[s].data();
    for (int k = 0; k < ring_n[s]; ++k) score[ring_xs[s][static_cast<std::size_t>(k)]] = 0;
    ring_n[s] = 0;
    if (y < img.height - b) {
      const int m = vision::fastPretest(img.row(y) + b, img.stride, n, threshold, pretest.data());
      for (int k = 0; k < m; ++k) {
        const int x = b + pretest[static_cast<std::size_t>(k)];
        // The segment test first: it rejects about half the pretest's survivors for less
        // than half the score's cost (the score alone would give the same corners).
        if (!vision::isFast9Corner(img, x, y, threshold)) continue;
        const int v = fastScore(img.row(y) + x, ring);
        if (v < threshold) continue;
        score[x] = v;
        ring_xs[s][static_cast<std::size_t>(ring_n[s]++)] = x;
      }
    }
    if (y - 1 < b) continue;
    const auto c = static_cast<std::size_t>((y - 1) % 3);
    const std::int32_t* above = ring_score[static_cast<std::size_t>((y + 1) % 3)].data();  // row y - 2
    const std::int32_t* row = ring_score[c].data();
    const std::int32_t* below = score;
    for (int k = 0; k < ring_n[c]; ++k) {
      const int x = ring_xs[c][static_cast<std::size_t>(k)];
      const std::int32_t v = row[x];
      const bool peak = v >= above[x - 1] && v >= above[x] && v >= above[x + 1] && v >= row[x - 1] && v > row[x + 1] &&
                        v > below[x - 1] && v > below[x] && v > below[x + 1];
      if (!peak) continue;
      level_dets.push_back(Detection{v, static_cast<std::int16_t>(x), static_cast<std::int16_t>(y - 1),
                                     static_cast<std::int16_t>(level)});
      if (level_dets.size() == level_dets.capacity()) keepBest(2 * budget);
    }
  }
  for (std::size_t s = 0; s < 3; ++s) {
    for (int k = 0; k < ring_n[s]; ++k) ring_score[s][static_cast<std::size_t>(ring_xs[s][static_cast<std::size_t>(k)])] = 0;
    ring_n[s] = 0;
  }
  // As cv::ORB: the 2 x budget strongest by FAST score go on to the Harris ranking.
  keepBest(2 * budget);
  for (Detection& d : level_dets) d.score = harrisScore25(img, d.x, d.y);
  keepBest(budget);
}

void OrbExtractor::Impl::smoothLevel(const ImageView8& img, int y_begin, int y_end) {
  // Output rows [y_begin, y_end), columns [4, width - 4): along rows two 5-boxes into a, the
  // first column 5-box (/4, so the second fits 16 bits) into b, the second back into a.
  y_begin = std::max(y_begin, kSmoothRadius);
  y_end = std::min(y_end, img.height - kSmoothRadius);
  if (y_begin >= y_end) return;
  const int w = img.width;
  const std::ptrdiff_t st = smooth_stride;
  for (int y = y_begin - 4; y < y_end + 4; ++y) smoothRow9(img.row(y), smooth_row.data(), smooth_a.data() + y * st, w);
  for (int y = y_begin - 2; y < y_end + 2; ++y)
    sumRows5<2>(smooth_a.data() + (y - 2) * st, st, smooth_b.data() + y * st, w);
  for (int y = y_begin; y < y_end; ++y) sumRows5<0>(smooth_b.data() + (y - 2) * st, st, smooth_a.data() + y * st, w);
}

int OrbExtractor::Impl::angleBin(const ImageView8& img, int x, int y) const {
  // Intensity centroid over the disc of radius kHalfPatch (Rublee et al.), rows taken in
  // mirrored pairs, each over a fixed 32-pixel span with the disc's weights (zero outside it)
  // so that the loops vectorise; exact integers.
  const std::uint8_t* c = img.data + y * img.stride + x - kHalfPatch;
  std::int64_t m10 = 0;
  std::int64_t m01 = 0;
  {
    const std::int16_t* wx = disc_x[0].data();
    std::int32_t sx = 0;
    for (int k = 0; k < kDiscSpan; ++k) sx += wx[k] * static_cast<std::int16_t>(c[k]);
    m10 += sx;
  }
  for (int dy = 1; dy <= kHalfPatch; ++dy) {
    const std::int16_t* wx = disc_x[static_cast<std::size_t>(dy)].data();
    const std::int16_t* in = disc_in[static_cast<std::size_t>(dy)].data();
    const std::uint8_t* up = c - dy * img.stride;
    const std::uint8_t* down = c + dy * img.stride;
    std::int32_t sx = 0;
    std::int32_t sd = 0;
    // 16-bit operands (sums <= 510, products <= 8160): the multiply-adds pair up in 16-bit
    // lanes into 32-bit sums.
    for (int k = 0; k < kDiscSpan; ++k) {
      const auto sum = static_cast<std::int16_t>(up[k] + down[k]);
      const auto diff = static_cast<std::int16_t>(down[k] - up[k]);
      sx += wx[k] * sum;
      sd += in[k] * diff;
    }
    m10 += sx;
    m01 += dy * sd;
  }
  // The bin k whose sector [12k, 12k + 12) degrees holds atan2(m01, m10), by the signs of
  // cross products with the sector's edges (integers: no atan2 to round differently).
  for (int k = 0; k < kAngleBins; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const std::int64_t from = bin_cos[i] * m01 - bin_sin[i] * m10;
    const std::int64_t to = bin_cos[i + 1] * m01 - bin_sin[i + 1] * m10;
    if (from >= 0 && to < 0) return k;
  }
  return 0;  // a flat patch (m = 0)
}

OrbDescriptor OrbExtractor::Impl::describe(int x, int y, int bin) const {
  const std::uint16_t* c = smooth_a.data() + y * static_cast<std::ptrdiff_t>(smooth_stride) + x;
  const std::int32_t* o = steered.data() + static_cast<std::ptrdiff_t>(bin) * 2 * kPairs;
  OrbDescriptor d{};
  for (std::size_t w = 0; w < d.size(); ++w) {
    std::uint64_t bits = 0;
    for (int i = 0; i < 64; ++i, o += 2) bits |= static_cast<std::uint64_t>(c[o[0]] < c[o[1]]) << i;
    d[w] = bits;
  }
  return d;
}

Status OrbExtractor::extract(ImageView8 image, std::span<const Corner> given, OrbFeatures* out) {
  if (out == nullptr) return {Errc::kInvalid, "OrbExtractor::extract: out is null"};
  if (image.empty()) return {Errc::kInvalid, "OrbExtractor::extract: empty image"};
  if (image.width != config_.width || image.height != config_.height)
    return {Errc::kInvalid, "OrbExtractor::extract: image is " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + ", configured for " +
                                std::to_string(config_.width) + "x" + std::to_string(config_.height)};
  const int cap = config_.max_features;
  if (static_cast<int>(out->features.capacity()) < cap || static_cast<int>(out->descriptors.capacity()) < cap)
    return {Errc::kFull, "OrbExtractor::extract: output capacity below max_features = " + std::to_string(cap)};

  Impl& im = *impl_;
  out->features.clear();
  out->descriptors.clear();
  im.feature_px.clear();
  const int border = kEdgeThreshold + 1;
  for (std::size_t i = 0; i < given.size() && out->size() < cap; ++i) {
    const auto x = static_cast<int>(std::lround(given[i].x));
    const auto y = static_cast<int>(std::lround(given[i].y));
    if (x < border || y < border || x >= image.width - border || y >= image.height - border) continue;
    OrbFeature f;
    f.x = given[i].x;
    f.y = given[i].y;
    f.given_index = static_cast<std::int32_t>(i);
    out->features.push_back(f);
    im.feature_px.push_back({static_cast<std::int16_t>(x), static_cast<std::int16_t>(y)});
  }
  const int n_given = out->size();
  int top_used = 0;
  if (n_given < cap) {
    top_used = im.top_level;
    im.buildPyramid(image, im.top_level);
    im.detected.clear();
    for (int l = config_.extra_min_level; l <= im.top_level; ++l) {
      im.detectLevel(im.levelView(image, l), l, config_.fast_threshold);
      im.detected.insert(im.detected.end(), im.level_dets.begin(), im.level_dets.end());
    }
    std::sort(im.detected.begin(), im.detected.end(), stronger);

    // The given corners by grid cell, for the duplicate test.
    const bool dedup = config_.min_distance_px > 0.0f && n_given > 0;
    const double r2 = static_cast<double>(config_.min_distance_px) * static_cast<double>(config_.min_distance_px);
    const auto cellOf = [&im](float x, float y) {
      const int cx = std::clamp(static_cast<int>(x) / im.grid_cell, 0, im.grid_cols - 1);
      const int cy = std::clamp(static_cast<int>(y) / im.grid_cell, 0, im.grid_rows - 1);
      return cy * im.grid_cols + cx;
    };
    if (dedup) {
      for (int g = 0; g < n_given; ++g) {
        const OrbFeature& f = out->features[static_cast<std::size_t>(g)];
        const auto cell = static_cast<std::size_t>(cellOf(f.x, f.y));
        im.grid_next[static_cast<std::size_t>(g)] = im.grid_head[cell];
        im.grid_head[cell] = g;
      }
    }
    for (const Detection& det : im.detected) {
      if (out->size() >= cap) break;
      const Impl::Level& lv = im.levels[static_cast<std::size_t>(det.level)];
      const double s = static_cast<double>(lv.scale);
      const auto x0 = static_cast<float>((det.x + 0.5) * s - 0.5);
      const auto y0 = static_cast<float>((det.y + 0.5) * s - 0.5);
      bool duplicate = false;
      if (dedup) {
        const int cx = std::clamp(static_cast<int>(x0) / im.grid_cell, 0, im.grid_cols - 1);
        const int cy = std::clamp(static_cast<int>(y0) / im.grid_cell, 0, im.grid_rows - 1);
        for (int gy = std::max(cy - 1, 0); gy <= std::min(cy + 1, im.grid_rows - 1) && !duplicate; ++gy) {
          for (int gx = std::max(cx - 1, 0); gx <= std::min(cx + 1, im.grid_cols - 1) && !duplicate; ++gx) {
            for (std::int32_t g = im.grid_head[static_cast<std::size_t>(gy * im.grid_cols + gx)]; g >= 0 && !duplicate;
                 g = im.grid_next[static_cast<std::size_t>(g)]) {
              const OrbFeature& f = out->features[static_cast<std::size_t>(g)];
              // Differences of floats and their squares are exact in double: no rounding
              // that a fused multiply-add could change.
              const double dx = static_cast<double>(x0) - static_cast<double>(f.x);
              const double dy = static_cast<double>(y0) - static_cast<double>(f.y);
              duplicate = dx * dx + dy * dy < r2;
            }
          }
        }
      }
      if (duplicate) continue;
      OrbFeature f;
      f.x = x0;
      f.y = y0;
      f.response = static_cast<float>(det.score) / 25.0f;
      f.level = det.level;
      out->features.push_back(f);
      im.feature_px.push_back({det.x, det.y});
    }
    if (dedup) {
      for (int g = 0; g < n_given; ++g) {
        const OrbFeature& f = out->features[static_cast<std::size_t>(g)];
        im.grid_head[static_cast<std::size_t>(cellOf(f.x, f.y))] = -1;
      }
    }
  }

  // Descriptors, level by level: smooth the rows the level's features need, then the
  // orientation on the level image and the steered tests on the smoothed one.
  const int n = out->size();
  out->descriptors.resize(static_cast<std::size_t>(n));
  for (int l = 0; l <= top_used; ++l) {
    int y_min = 1 << 30, y_max = -1;
    for (int i = 0; i < n; ++i) {
      if (out->features[static_cast<std::size_t>(i)].level != l) continue;
      y_min = std::min<int>(y_min, im.feature_px[static_cast<std::size_t>(i)][1]);
      y_max = std::max<int>(y_max, im.feature_px[static_cast<std::size_t>(i)][1]);
    }
    if (y_max < 0) continue;
    const ImageView8 img = im.levelView(image, l);
    im.smoothLevel(img, y_min - kPatternReach, y_max + kPatternReach + 1);
    for (int i = 0; i < n; ++i) {
      OrbFeature& f = out->features[static_cast<std::size_t>(i)];
      if (f.level != l) continue;
      const int x = im.feature_px[static_cast<std::size_t>(i)][0];
      const int y = im.feature_px[static_cast<std::size_t>(i)][1];
      const int bin = im.angleBin(img, x, y);
      f.angle_deg = (static_cast<float>(bin) + 0.5f) * (360.0f / kAngleBins);
      out->descriptors[static_cast<std::size_t>(i)] = im.describe(x, y, bin);
    }
  }
  return Status::ok();
}

}  // namespace flyvo::reloc
