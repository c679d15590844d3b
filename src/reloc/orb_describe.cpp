#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

#include "orb_impl.h"
#include "splitmix64.h"

namespace flyvo::reloc {
namespace {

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

void OrbExtractor::Impl::initDescriptorTables(const OrbExtractorConfig& config) {
  // The steered pattern for each bin, rotated by the bin's centre angle.
  smooth_stride = config.width;
  const auto pattern = makePattern();
  steered.resize(static_cast<std::size_t>(kAngleBins) * 2 * kPairs);
  for (int b = 0; b < kAngleBins; ++b) {
    const double a = (b + 0.5) * (2.0 * std::numbers::pi / kAngleBins);
    const double ca = std::cos(a), sa = std::sin(a);
    for (int i = 0; i < kPairs; ++i) {
      for (int j = 0; j < 2; ++j) {
        const Point& p = pattern[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
        const auto rx = static_cast<int>(std::lround(p.x * ca - p.y * sa));
        const auto ry = static_cast<int>(std::lround(p.x * sa + p.y * ca));
        steered[static_cast<std::size_t>((b * kPairs + i) * 2 + j)] = ry * smooth_stride + rx;
      }
    }
  }
  for (int k = 0; k <= kAngleBins; ++k) {
    const double a = k * (2.0 * std::numbers::pi / kAngleBins);
    bin_cos[static_cast<std::size_t>(k)] = std::lround(std::cos(a) * 32768.0);
    bin_sin[static_cast<std::size_t>(k)] = std::lround(std::sin(a) * 32768.0);
  }
  for (int dy = 0; dy <= kHalfPatch; ++dy) {
    const int half_width = static_cast<int>(std::sqrt(static_cast<double>(kHalfPatch * kHalfPatch - dy * dy)));
    for (int k = 0; k < kDiscSpan; ++k) {
      const int dx = k - kHalfPatch;
      const bool inside = std::abs(dx) <= half_width;
      disc_x[static_cast<std::size_t>(dy)][static_cast<std::size_t>(k)] = static_cast<std::int16_t>(inside ? dx : 0);
      disc_in[static_cast<std::size_t>(dy)][static_cast<std::size_t>(k)] = static_cast<std::int16_t>(inside ? 1 : 0);
    }
  }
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

void OrbExtractor::Impl::describeAll(const ImageView8& image, int top_used, OrbFeatures* out) {
  // Descriptors, level by level: smooth the rows the level's features need, then the
  // orientation on the level image and the steered tests on the smoothed one.
  const int n = out->size();
  out->descriptors.resize(static_cast<std::size_t>(n));
  for (int l = 0; l <= top_used; ++l) {
    int y_min = 1 << 30, y_max = -1;
    for (int i = 0; i < n; ++i) {
      if (out->features[static_cast<std::size_t>(i)].level != l) continue;
      y_min = std::min<int>(y_min, feature_px[static_cast<std::size_t>(i)][1]);
      y_max = std::max<int>(y_max, feature_px[static_cast<std::size_t>(i)][1]);
    }
    if (y_max < 0) continue;
    const ImageView8 img = levelView(image, l);
    smoothLevel(img, y_min - kPatternReach, y_max + kPatternReach + 1);
    for (int i = 0; i < n; ++i) {
      OrbFeature& f = out->features[static_cast<std::size_t>(i)];
      if (f.level != l) continue;
      const int x = feature_px[static_cast<std::size_t>(i)][0];
      const int y = feature_px[static_cast<std::size_t>(i)][1];
      const int bin = angleBin(img, x, y);
      f.angle_deg = (static_cast<float>(bin) + 0.5f) * (360.0f / kAngleBins);
      out->descriptors[static_cast<std::size_t>(i)] = describe(x, y, bin);
    }
  }
}

}  // namespace flyvo::reloc
