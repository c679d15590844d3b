#include <algorithm>
#include <cmath>

#include "flyvo/vision/fast.h"
#include "flyvo/vision/kernels.h"
#include "orb_impl.h"

namespace flyvo::reloc {
namespace {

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

// Strongest first; a total order, so the selection never depends on the sort's whims.
bool stronger(const Detection& a, const Detection& b) {
  if (a.score != b.score) return a.score > b.score;
  if (a.level != b.level) return a.level < b.level;
  if (a.y != b.y) return a.y < b.y;
  return a.x < b.x;
}

}  // namespace

void OrbExtractor::Impl::initLevels(const OrbExtractorConfig& config) {
  const int n_levels = config.levels;
  levels.resize(static_cast<std::size_t>(n_levels));
  half_sample = config.scale_factor == 2.0f;
  double scale = 1.0;
  for (int l = 0; l < n_levels; ++l) {
    Level& lv = levels[static_cast<std::size_t>(l)];
    if (l == 0) {
      lv.width = config.width;
      lv.height = config.height;
    } else {
      const Level& below = levels[static_cast<std::size_t>(l - 1)];
      scale *= static_cast<double>(config.scale_factor);
      if (half_sample) {
        lv.width = below.width / 2;
        lv.height = below.height / 2;
      } else {
        lv.width = std::max(1, static_cast<int>(std::lround(config.width / scale)));
        lv.height = std::max(1, static_cast<int>(std::lround(config.height / scale)));
      }
      lv.image.resize(lv.width, lv.height);
      if (!half_sample) {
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
    if (lv.width > 2 * kEdgeThreshold && lv.height > 2 * kEdgeThreshold) top_level = l;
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
    Level& lv = levels[static_cast<std::size_t>(l)];
    lv.budget = l + 1 == n_levels ? std::max(0, config.max_features - assigned)
                                  : static_cast<int>(std::lround(config.max_features * g / norm));
    assigned += lv.budget;
  }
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
    for (int k = 0; k < ring_n[s]; ++k)
      ring_score[s][static_cast<std::size_t>(ring_xs[s][static_cast<std::size_t>(k)])] = 0;
    ring_n[s] = 0;
  }
  // As cv::ORB: the 2 x budget strongest by FAST score go on to the Harris ranking.
  keepBest(2 * budget);
  for (Detection& d : level_dets) d.score = harrisScore25(img, d.x, d.y);
  keepBest(budget);
}

void OrbExtractor::Impl::addDetections(const ImageView8& image, const OrbExtractorConfig& config, int n_given,
                                       OrbFeatures* out) {
  buildPyramid(image, top_level);
  detected.clear();
  for (int l = config.extra_min_level; l <= top_level; ++l) {
    detectLevel(levelView(image, l), l, config.fast_threshold);
    detected.insert(detected.end(), level_dets.begin(), level_dets.end());
  }
  std::sort(detected.begin(), detected.end(), stronger);

  // The given corners by grid cell, for the duplicate test.
  const bool dedup = config.min_distance_px > 0.0f && n_given > 0;
  const double r2 = static_cast<double>(config.min_distance_px) * static_cast<double>(config.min_distance_px);
  const auto cellOf = [this](float x, float y) {
    const int cx = std::clamp(static_cast<int>(x) / grid_cell, 0, grid_cols - 1);
    const int cy = std::clamp(static_cast<int>(y) / grid_cell, 0, grid_rows - 1);
    return cy * grid_cols + cx;
  };
  if (dedup) {
    for (int g = 0; g < n_given; ++g) {
      const OrbFeature& f = out->features[static_cast<std::size_t>(g)];
      const auto cell = static_cast<std::size_t>(cellOf(f.x, f.y));
      grid_next[static_cast<std::size_t>(g)] = grid_head[cell];
      grid_head[cell] = g;
    }
  }
  for (const Detection& det : detected) {
    if (out->size() >= config.max_features) break;
    const Level& lv = levels[static_cast<std::size_t>(det.level)];
    const double s = static_cast<double>(lv.scale);
    const auto x0 = static_cast<float>((det.x + 0.5) * s - 0.5);
    const auto y0 = static_cast<float>((det.y + 0.5) * s - 0.5);
    bool duplicate = false;
    if (dedup) {
      const int cx = std::clamp(static_cast<int>(x0) / grid_cell, 0, grid_cols - 1);
      const int cy = std::clamp(static_cast<int>(y0) / grid_cell, 0, grid_rows - 1);
      for (int gy = std::max(cy - 1, 0); gy <= std::min(cy + 1, grid_rows - 1) && !duplicate; ++gy) {
        for (int gx = std::max(cx - 1, 0); gx <= std::min(cx + 1, grid_cols - 1) && !duplicate; ++gx) {
          for (std::int32_t g = grid_head[static_cast<std::size_t>(gy * grid_cols + gx)]; g >= 0 && !duplicate;
               g = grid_next[static_cast<std::size_t>(g)]) {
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
    feature_px.push_back({det.x, det.y});
  }
  if (dedup) {
    for (int g = 0; g < n_given; ++g) {
      const OrbFeature& f = out->features[static_cast<std::size_t>(g)];
      grid_head[static_cast<std::size_t>(cellOf(f.x, f.y))] = -1;
    }
  }
}

}  // namespace flyvo::reloc
